"""The `whirl` command line: main.py parses and reports errors; one module per command group
(scene: run/integrators/schema; integration: stability, accuracy; sweep: sweep/query/rerun;
reproduce: the paper's figures and report; hook: the hook studies)."""
