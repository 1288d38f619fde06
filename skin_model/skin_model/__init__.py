"""
The two papers' equations as pure, typed Python: skins, segments, kinematics and control laws.

Nothing here imports rclpy: nodes, the simulator and offline tools all call these functions, so
each equation exists once (docs/design.md §2). Equation numbers cite the 2019 paper ("Robotic Skins
That Learn to Control Passive Structures") and the 2018 paper ("State and Stiffness Estimation
using Robotic Fabrics"); sensors and actuators use the 2019 numbering 1..4 everywhere.
"""
