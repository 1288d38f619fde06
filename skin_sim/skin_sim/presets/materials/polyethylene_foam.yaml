# True material "polyethylene_foam": the 2018 hollow polyethylene foam cylinder in a skin.
name: polyethylene_foam
# Neither paper reports this K_b; ours: a closed-cell PE foam of 30 kg/m^3 has E ~ 0.5 MPa
# (Gibson-Ashby: E_s (rho/rho_s)^2 = 0.2 GPa (30/920)^2 = 0.21 MPa for the cell edges, plus the
# closed-cell face term; 0.3-1 MPa is typical of such foams). I of the 35.0 / 18 mm tube (2018
# §IV-C) is 6.85e-8 m^4, so the bare foam is 34 kN mm^2. The skin's own share, from the two 2019
# segments (65 - 19.5 and 105 - 39.5 kN mm^2), averages 56 kN mm^2. Total: 90 kN mm^2.
bending_stiffness: 0.090    # N m^2
radius: 0.0175              # m, 35.0 mm outer diameter (2018 §IV-C)
length: 0.100               # m, the active fabric length s (2018 §IV-C)
# density (30 kg/m^3) and inner_radius (9 mm): taken from skin_model.defaults.MATERIALS.
damping_time: 0.12          # s, foams are lossier than the elastomers
# Foam creeps markedly (2018 §IV-C: it compresses instead of stretching).
creep_ratio: 0.10
creep_time: 3.0             # s
