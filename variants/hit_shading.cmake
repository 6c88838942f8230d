# Hit-point shading (paper 5.5): the surface shader (texture, bump) evaluated at every ray hit
# as a conventional ray tracer does, its derivatives from three evaluations per hit, instead of
# split-phase shading at grid vertices.
razor_add_variant(NAME hit_shading SWITCHES SPLIT_SHADING=0)
