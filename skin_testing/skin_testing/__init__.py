"""The skin stack's test helpers, imported by tests and benchmarks only, never by a node."""
