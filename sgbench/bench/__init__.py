"""Benchmarks of the hot paths (``sgbench bench ...``), each against a bare baseline
measured in the same run, so that the ratio survives a noisy machine."""
