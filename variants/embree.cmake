# The comparison tracer (issue 6): Razor's camera, sampling, lights, BRDFs and effects with Embree 3
# as the visibility engine, every base patch pre-tessellated uniformly at the rate primary rays
# need (Razor's own tessellation, as quads), RTC_SCENE_FLAG_ROBUST. A new BVH every frame
# (RTC_SCENE_FLAG_DYNAMIC, RTC_BUILD_QUALITY_LOW) at the frame's own tessellation rates: what an
# Embree user does for a dynamic scene whose level of detail follows the camera, and the fair
# choice for one-frame jobs (variants/embree_refit.cmake refits instead).
razor_add_variant(NAME embree SWITCHES EMBREE_ENGINE=1)
