# As variants/embree.cmake, but frame to frame the BVH is refit: the first frame's tessellation
# rates and tree, vertices moved (bench/embree_bench.cpp BM_EmbreeFrameUpdate: refit about 3x
# cheaper per frame on the animated Courtyard, trace speed within 10%). Correct only while the
# topology and the first frame's rates still suit the view; the first frame is a full build at
# refit quality (slower than variants/embree's).
razor_add_variant(NAME embree_refit SWITCHES EMBREE_ENGINE=1 EMBREE_REFIT=1)
