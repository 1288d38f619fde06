# Geometry of one continuum segment as learned in situ by its skin (2019 Sec. V-A).
# Published latched (transient local, depth 1) on <robot>/segN/geometry.

std_msgs/Header header      # stamp: when the geometry was measured; frame_id: segment base frame

float64 radius              # segment radius r, m (2019 Eq 4, horizontal sensors)
float64 length              # segment length l_seg, m (mean of the four vertical rest lengths)
float64[4] rest_lengths     # rest length of vertical sensors 1..4 (2019 numbering), m
float64 curvature_offset    # constant curvature correction e added by the estimator, 1/m (2018 Eq 5)
