"""The value types of the ``aac-jax`` flags, as tyro constructor specs.

tyro builds every command's flags from dataclasses and their field docstrings; these are
the values it cannot infer from a type alone: adviser gains ``KP,KI,KD[,T]``, numbers that
must be positive or finite, ``all|N`` devices, ``I,J`` dimensions, ``W,W`` widths, env
settings ``NAME=VALUE``, and booleans written ``true``/``false`` (config fields take a
value, as they do in a config file).  A bad value raises BadInput with a message that
the CLI prints on one line.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Annotated, Any, Callable, NamedTuple, Optional

import tyro
from tyro.constructors import PrimitiveConstructorSpec

from aac_jax.advising.specs import AdviserSpec, format_spec, parse_spec, spec_types
from aac_jax.core import config as config_lib
from aac_jax.errors import BadInput


def value_spec(metavar: str, parse: Callable[[str], Any], kind, show: Callable[[Any], str] = str):
    """A one-value flag: ``parse`` turns its text into the value (BadInput on bad text)."""
    return PrimitiveConstructorSpec(
        nargs=1,
        metavar=metavar,
        instance_from_str=lambda args: parse(args[0]),
        is_instance=lambda x: isinstance(x, kind),
        str_from_instance=lambda x: [show(x)],
    )


def parse_bool(text: str) -> bool:
    low = str(text).strip().lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise BadInput(f"expected true/false, got {text!r}")


def parse_finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise BadInput(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise BadInput(f"expected a finite number, got {text!r}")
    return value


def parse_positive_float(text: str) -> float:
    value = parse_finite(text)
    if value <= 0:
        raise BadInput(f"must be > 0, got {value:g}")
    return value


def parse_int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise BadInput(f"expected an integer, got {text!r}") from None


def parse_positive_int(text: str) -> int:
    value = parse_int(text)
    if value < 1:
        raise BadInput(f"must be >= 1, got {value}")
    return value


def parse_unit_interval(text: str) -> float:
    value = parse_finite(text)
    if not 0 < value <= 1:
        raise BadInput(f"must be in (0, 1], got {value:g}")
    return value


def parse_seed(text: str) -> int:
    value = parse_int(text)
    if not 0 <= value < 2**32:
        raise BadInput(f"a seed must be in [0, 2^32), got {value}")
    return value


def parse_widths(text: str) -> tuple[int, ...]:
    try:
        widths = tuple(int(w) for w in str(text).split(","))
    except ValueError:
        raise BadInput(f"hidden sizes must be integers like 128,128, got {text!r}") from None
    return widths


def parse_dims(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(d) for d in str(text).split(","))
    except ValueError:
        raise BadInput(f"--dims must be integers like 0,1, got {text!r}") from None


def parse_name_value(text: str, what: str = "env settings") -> tuple[str, Any]:
    """``NAME=VALUE``; the value is read as JSON when it parses (numbers, lists), else kept as text;
    ``what`` names the flag's values in the refusal."""
    if "=" not in text:
        raise BadInput(f"{what} are NAME=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    try:
        parsed = json.loads(value)
    except json.JSONDecodeError:
        parsed = value
    return key.strip(), config_lib.tuplify(parsed)


Bool = Annotated[bool, value_spec("BOOL", parse_bool, bool, lambda x: str(x).lower())]
"""A boolean that takes a value: true/false, yes/no, on/off, 1/0."""
FiniteFloat = Annotated[float, value_spec("FLOAT", parse_finite, (int, float))]
PositiveFloat = Annotated[float, value_spec("FLOAT", parse_positive_float, (int, float))]
Int = Annotated[int, value_spec("INT", parse_int, int)]
PositiveInt = Annotated[int, value_spec("N", parse_positive_int, int)]
UnitInterval = Annotated[float, value_spec("FLOAT", parse_unit_interval, (int, float))]
"""A number in (0, 1]."""
Seed = Annotated[int, value_spec("SEED", parse_seed, int)]
"""A reset or PRNG seed in [0, 2^32)."""
GainsFlag = Annotated[AdviserSpec, value_spec("KP,KI,KD[,T]|KIND:GAINS", parse_spec, tuple, format_spec)]
"""An adviser: PID gains, or a kind and its gains (``adaptive:``, ``antiwindup:``, ``attitude:``, ``pose:``;
see ``aac_jax.advising.specs``)."""
Widths = Annotated[tuple, value_spec("W,W", parse_widths, tuple, lambda w: ",".join(map(str, w)))]
Dims = Annotated[tuple, value_spec("I,J", parse_dims, tuple, lambda d: ",".join(map(str, d)))]


def _name_values(what: str):
    """A NAME=VALUE flag whose refusal names what its values are."""
    parse = lambda text: parse_name_value(text, what)  # noqa: E731
    return Annotated[tuple, value_spec("NAME=VALUE", parse, tuple, lambda kv: f"{kv[0]}={json.dumps(kv[1])}")]


NameValue = _name_values("env settings")
AgentSetting = _name_values("agent settings (--agent-set)")
AgentHyper = _name_values("agent hyperparameters (--agent-hyper)")
Devices = Annotated[str, value_spec("all|N", str.strip, str)]
"""``all`` or a device count; checked against the visible devices by ``xla.sharding.parse_devices``."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class PluginFlags:
    """The flag every command has: plug-ins to import first (:mod:`aac_jax.plugins`)."""

    plugin: Annotated[tuple[str, ...], tyro.conf.UseAppendAction] = ()
    """A plug-in MODULE (or FILE.py) to import first, whose register() calls add envs, agents or adviser
    kinds; repeat for more. Installed plug-ins (entry points) and the AAC_JAX_PLUGINS variable
    (comma-separated) load without it."""


def plugin_args(argv) -> list[str]:
    """The values of every ``--plugin`` in ``argv`` (read before the command line is parsed, since
    the plug-ins' registrations decide what the other flags accept)."""
    found = []
    for i, arg in enumerate(argv):
        if arg == "--plugin" and i + 1 < len(argv):
            found.append(argv[i + 1])
        elif arg.startswith("--plugin="):
            found.append(arg.split("=", 1)[1])
    return found


def prescan(argv, flag: str) -> Optional[str]:
    """The last value of ``--FLAG`` in ``argv`` (None when absent): what the help of the flags that
    depend on it (``--env-set`` on ``--env``, ``--agent-set`` on ``--algo``) describes."""
    value = None
    for i, arg in enumerate(argv):
        if arg == flag and i + 1 < len(argv):
            value = argv[i + 1]
        elif arg.startswith(flag + "="):
            value = arg.split("=", 1)[1]
    return value


# ---- TrainConfig and Hyperparameters as flags ------------------------------------------------

_NAME_VALUE_FIELDS = ("env_overrides", "agent_settings", "agent_hyper")
"""The NAME=VALUE fields, whose repeated names the command line folds into one (the last)."""
_FIELD_FLAGS = {
    # field: (flag type, flag name if not the field's) where the field's own annotation is not what the CLI takes
    "env_overrides": (tuple[NameValue, ...], "env-set"),
    "agent_settings": (tuple[AgentSetting, ...], "agent-set"),
    "agent_hyper": (tuple[AgentHyper, ...], "agent-hyper"),
    "hidden_sizes": (Widths, None),
    "eval_advisers": (tuple[GainsFlag, ...], "eval-adviser"),
    "train_adviser": (GainsFlag, None),
    "her_relabel_prob": (Optional[FiniteFloat], None),
}
_BY_TYPE = {int: Int, float: FiniteFloat}


def _field_type(name: str, annotation):
    import tyro

    if name in _FIELD_FLAGS:
        kind, flag = _FIELD_FLAGS[name]
        if flag is None:
            return kind
        # a repeatable flag under the CLI's own (singular) name
        return Annotated[kind, tyro.conf.UseAppendAction, tyro.conf.arg(name=flag)]
    if name == "hyper":
        return Annotated[annotation, tyro.conf.OmitArgPrefixes]
    if annotation is bool:  # takes a value, as in a config file, rather than --x/--no-x
        return Annotated[Bool, tyro.conf.FlagConversionOff]
    return _BY_TYPE.get(annotation, annotation)


_REPEATED_HELP = {
    "env_overrides": "A setting of the --env env, e.g. --env-set max_steps=500 ({env_settings}).",
    "eval_advisers": "An adviser evaluated on the same weights ({adviser_forms}).",
    "agent_settings": "A setting of the --algo agent, e.g. --agent-set policy_delay=3 ({settings}).",
    "agent_hyper": "A traced hyperparameter of the --algo agent's own, e.g. --agent-hyper alpha_lr=1e-3 ({hyper}).",
}


class HelpFor(NamedTuple):
    """Which agent and env the help of ``--agent-set``, ``--agent-hyper`` and ``--env-set`` describes
    (the ``--algo`` and ``--env`` of the command line, else the defaults)."""

    algo: str = "sac"
    env: str = "mass_spring_damper"


def _help(field, repeated: dict, about: HelpFor):
    if field.name == "algo":  # the registry's agents, not a list typed here
        from aac_jax import agents

        return f"The off-policy agent: one of {', '.join(agents.names())} (sac is the paper's)."
    if field.name not in repeated:
        return field.helptext
    text = _REPEATED_HELP[field.name].format(
        settings=_agent_fields(about.algo, "Settings"),
        hyper=_agent_fields(about.algo, "Hyper"),
        env_settings=_env_fields(about.env),
        adviser_forms=_adviser_forms(),
    )
    return f"{text} (default: {_show(repeated[field.name])})"


def _adviser_forms() -> str:
    """How every registered adviser kind is written, as the registry has it."""
    from aac_jax.advising import registry as kinds

    return ", ".join(kinds.forms().values())


def _agent_fields(algo: str, what: str) -> str:
    """The agent's ``Settings`` or ``Hyper`` fields with their types, defaults and docstrings."""
    from aac_jax import agents

    try:
        lines = agents.describe(algo, what)
    except BadInput:
        return f"--algo {algo!r} is not a registered agent: one of {', '.join(agents.names())}"
    other = "; `--algo NAME --help` for another agent's"
    return f"{algo}'s: " + ("; ".join(lines) if lines else "none") + other


def _env_fields(env: str) -> str:
    """The env's config fields with their types, ranges, defaults and docstrings."""
    from aac_jax import envs, fields

    try:
        env_cls, config_cls, _ = envs.spec(env)
    except BadInput:
        return f"--env {env!r} is not a registered env (`aac-jax envs` lists them)"
    lines = fields.describe(config_cls, getattr(env_cls, "config_ranges", {}), getattr(env_cls, "config_choices", {}))
    return f"{env}'s: " + "; ".join(lines) + "; `--env NAME --help` for another env's"


def _show(values) -> str:
    if not values:
        return "none"
    return ", ".join(v.label if isinstance(v, spec_types()) else f"{v[0]}={json.dumps(v[1])}" for v in values)


def config_registry(about: HelpFor = HelpFor()):
    """A tyro registry that turns TrainConfig and Hyperparameters into the train command's flags.

    tyro reads each field's docstring for its help; this rule only swaps the value types above
    in (and keeps the hyperparameters' flags unprefixed: ``--q-lr``, not ``--hyper.q-lr``);
    ``about`` names the agent and env whose own settings the help lists.
    """
    from tyro.constructors import ConstructorRegistry, StructConstructorSpec

    registry = ConstructorRegistry()
    inside: set = set()

    @registry.struct_rule
    def config_rule(info):
        if info.type not in (config_lib.TrainConfig, config_lib.Hyperparameters) or info.type in inside:
            return None
        inside.add(info.type)
        try:  # tyro's own dataclass rule (this one steps aside), with its docstring help
            spec = ConstructorRegistry.get_struct_spec(info)
        finally:
            inside.discard(info.type)
        # A repeatable flag given at all replaces its default (tyro's append would extend it), so
        # those fields start empty and an empty one gets its default back.
        repeated = {f.name: f.default for f in spec.fields if f.name in _FIELD_FLAGS and _FIELD_FLAGS[f.name][1]}
        fields = tuple(
            dataclasses.replace(
                f,
                type=_field_type(f.name, f.type),
                default=() if f.name in repeated else f.default,
                helptext=_help(f, repeated, about),
            )
            for f in spec.fields
        )

        def instantiate(*args, **kwargs):
            for name, default in repeated.items():
                if kwargs.get(name) == ():
                    kwargs[name] = default
            for name in _NAME_VALUE_FIELDS:  # a NAME given again overrides it: one value recorded, the last
                if kwargs.get(name):
                    kwargs[name] = tuple(dict(kwargs[name]).items())
            return spec.instantiate(*args, **kwargs)

        return StructConstructorSpec(instantiate=instantiate, fields=fields)

    return registry
