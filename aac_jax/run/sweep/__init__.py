"""Batch sweeps: the spec (``spec``), the resumable run (``run``, ``state``) and the report
(``report``)."""
