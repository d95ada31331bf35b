"""Headless runs: run configuration, the SQLite store, the runner, export, the genome
file and the bundled bodies. No UI, no HTTP."""
