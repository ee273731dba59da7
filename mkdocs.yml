site_name: AAC-JAX
site_description: Adviser-Actor-Critic in JAX, with PID advisers, SAC+HER and pure JAX goal environments (closed-form or MJX physics) compiled into one program
docs_dir: docs
strict: true
extra_css:
  - stylesheets/extra.css
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - docs/hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
exclude_docs: |
  hooks.py
nav:
  - Getting started: index.md
  - The method: method.md
  - The command line: cli.md
  - Tutorials:
      - Your own env: tutorials/own-env.md
      - Your own adviser: tutorials/adviser.md
      - "Plug-ins: your agent, adviser kind and env": tutorials/plugins.md
      - AAC on a pretrained policy: tutorials/pretrained.md
      - A sweep: tutorials/sweep.md
      - Choosing gains: tutorials/gains.md
      - Flying over MAVLink: tutorials/mavlink.md
      - Fetch as MJX envs: tutorials/fetch.md
  - Python API: python-api.md
  - Reference:
      - Commands: reference/cli.md
      - API: reference/api.md
  - Results:
      - The paper's sweep: results/paper.md
      - "The paper at 32 seeds, two sets": results/paper32.md
      - The stability test, pre-registered: results/stability-prereg.md
      - "Advisers tuned on set a, quoted on set b": results/held-out.md
      - "Advisers tuned on set b, quoted on set a": results/held-out-reverse.md
      - SAC and TD3 behind advisers: results/td3.md
      - Benchmarks: results/benchmarks.md
      - Beyond the paper: results/beyond.md
      - Advisers tuned and validated: results/advisers.md
      - Flights like for like: results/flights.md
      - Pretrained, the authors' protocol: results/pretrained-authors.md
      - Pretrained, soundly: results/pretrained-sound.md
      - Stable-Baselines3 behind an adviser: results/compat.md
      - Fetch, trained here: results/fetch.md
      - "Fetch sweep: reach on CPU": results/fetch-reach-cpu.md
      - "Fetch sweep: push on CPU": results/fetch-push-cpu.md
      - "Fetch sweep: push on a GPU": results/fetch-push-gpu.md
      - "Fetch sweep: push on a GPU, inputs standardised": results/fetch-push-gpu-normalised.md
      - "Fetch sweep: push on a GPU, one update per env step": results/fetch-push-gpu-update-heavy.md
      - "Fetch sweep: push on a GPU, one update per env step, 8 seeds": results/fetch-push-gpu-8-seeds.md
      - "Fetch sweep: pick-and-place on a GPU, one update per env step": results/fetch-pick-and-place-gpu-update-heavy.md
  - Layout: layout.md
  - Notes on the CPU backend: cpu-backend.md
