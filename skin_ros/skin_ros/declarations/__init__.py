"""
Every node's parameter declarations, importable without rclpy (docs/design.md §2).

A node declares its parameters on itself from these dataclasses (skin_ros.params.ParameterTable);
the session checks an experiment's node parameters and the bag replay rebuilds a recorded node's
settings from the same declarations (skin_ros.parameter_spec.check_values), so no default is
written twice and no package imports another node package for it.
"""
