"""Configuration, launch files and experiment tooling of the skin stack."""
