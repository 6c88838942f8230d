# Uniform level of detail (paper Figure 9): every ray of a frame uses one fixed level, the one
# that tessellates the nearest visible geometry as finely as adaptive LOD would.
razor_add_variant(NAME uniform_lod SWITCHES ADAPTIVE_LOD=0)
