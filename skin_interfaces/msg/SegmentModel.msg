# Control model of one segment: geometry plus bending stiffness (2019 Eqs 2, 5-7).
# Published latched (transient local, depth 1) on <robot>/segN/model by the learner, and by a
# controller with adapt: true (ADAPTED); a reader takes the newest by header.stamp.

uint8 CONFIGURED=0          # bending_stiffness comes from the configuration file
uint8 LEARNED=1             # bending_stiffness was learned by the learn_stiffness action
uint8 ADAPTED=2             # bending_stiffness is a controller's online estimate (adapt: true)

std_msgs/Header header      # stamp: when this model was made

float64 radius              # segment radius r, m
float64 length              # segment length l_seg, m
float64[4] rest_lengths     # rest length of vertical sensors 1..4, m
float64 curvature_offset    # curvature correction e, 1/m

float64 bending_stiffness       # K_b of segment and skin together, N m^2 (1 kN mm^2 = 1e-3 N m^2)
float64 bending_stiffness_std   # sample standard deviation of K_b, N m^2 (0 when configured)
uint32 stiffness_samples        # number of samples averaged into bending_stiffness (0 when configured)
uint8 stiffness_source          # CONFIGURED, LEARNED or ADAPTED
