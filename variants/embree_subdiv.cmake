# The comparison tracer with Embree's own Catmull-Clark subdivision surfaces (creases, corners,
# holes, edge levels from camera distance, displacement through Embree's displacement function);
# bilinear meshes pre-tessellated as in variants/embree.cmake; BVH rebuilt every frame.
razor_add_variant(NAME embree_subdiv SWITCHES EMBREE_ENGINE=1 EMBREE_SUBDIVISION=1)
