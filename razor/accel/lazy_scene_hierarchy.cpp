#include "razor/accel/lazy_scene_hierarchy.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <numeric>

namespace razor {

namespace {

bool usable(const Bounds3f& b) { return !b.empty() && isFinite(b.lower) && isFinite(b.upper); }

// A world box padded by `pad` and a rounding margin generous enough for the difference
// between transforming a box and transforming the points inside it.
Bounds3f padded(const Bounds3f& b, Vec3f pad) {
  const Bounds3f p{b.lower - pad, b.upper + pad};
  const Vec3f margin = (max(abs(p.lower), abs(p.upper)) + p.diagonal()) * 4e-6f;  // ~64 ulps
  return {p.lower - margin, p.upper + margin};
}

// The object-space clusters of one mesh: median splits of the patch centroids on the widest
// axis, down to kLeafPatches.
void buildClusters(const std::vector<Bounds3f>& boxes, MeshClusterCache::Mesh* out) {
  out->clusters.clear();
  out->order.resize(boxes.size());
  std::iota(out->order.begin(), out->order.end(), 0u);
  if (boxes.empty()) return;
  struct Job {
    int cluster;
    uint32_t first, count;
  };
  out->clusters.push_back({});
  std::vector<Job> stack{{0, 0, uint32_t(boxes.size())}};
  while (!stack.empty()) {
    const Job j = stack.back();
    stack.pop_back();
    Bounds3f box, centroids;
    for (uint32_t i = j.first; i < j.first + j.count; ++i) {
      const Bounds3f& b = boxes[out->order[i]];
      if (!usable(b)) continue;
      box.extend(b);
      centroids.extend(b.center());
    }
    MeshClusterCache::Cluster& c = out->clusters[j.cluster];
    c.box = box;
    c.first = j.first;
    c.count = j.count;
    if (j.count <= MeshClusterCache::kLeafPatches) continue;
    const int axis = centroids.empty() ? 0 : maxDimension(centroids.diagonal());
    const uint32_t mid = j.first + j.count / 2;
    std::nth_element(out->order.begin() + j.first, out->order.begin() + mid, out->order.begin() + j.first + j.count,
                     [&](uint32_t a, uint32_t b) {
                       const float ca = usable(boxes[a]) ? boxes[a].center()[axis] : 0.f;
                       const float cb = usable(boxes[b]) ? boxes[b].center()[axis] : 0.f;
                       return ca < cb || (ca == cb && a < b);
                     });
    const int left = int(out->clusters.size()), right = left + 1;
    out->clusters.push_back({});
    out->clusters.push_back({});
    out->clusters[j.cluster].left = left;
    out->clusters[j.cluster].right = right;
    stack.push_back({right, mid, j.first + j.count - mid});
    stack.push_back({left, j.first, mid - j.first});
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Per-mesh clusters

void MeshClusterCache::update(const Scene& scene, const std::vector<const CatmullClarkMesh*>& surfaces,
                              const std::vector<char>& used) {
  meshes_.resize(scene.meshes.size());
  tbb::parallel_for(size_t(0), scene.meshes.size(), [&](size_t m) {
    if (!used[m]) return;
    const razor::Mesh& mesh = scene.meshes[m];
    const CatmullClarkMesh* surface = m < surfaces.size() ? surfaces[m] : nullptr;
    Mesh& cached = meshes_[m];
    if (cached.valid && cached.catmullClark == (surface != nullptr) && cached.positions == mesh.positions) return;
    const size_t count = surface ? size_t(surface->patchCount()) : mesh.patches.size();
    std::vector<Bounds3f> boxes(count);
    for (size_t p = 0; p < count; ++p) {
      if (surface) {
        boxes[p] = surface->patchBounds(int(p));
      } else {
        for (int k = 0; k < 4; ++k) boxes[p].extend(mesh.positions[mesh.patches[p].v[k]]);
      }
    }
    buildClusters(boxes, &cached);
    cached.positions = mesh.positions;
    cached.catmullClark = surface != nullptr;
    cached.valid = true;
  });
}

// ---------------------------------------------------------------------------------------------
// The hierarchy

struct PatchHierarchy::Slot {
  std::atomic<uint8_t> state{0};  // 0: closed, 1: opening, 2: open
  std::vector<BuildItem> children;

  template <typename Make>
  const std::vector<BuildItem>& once(Make&& make) {
    uint8_t s = state.load(std::memory_order_acquire);
    if (s == 2) return children;
    s = 0;
    if (state.compare_exchange_strong(s, 1, std::memory_order_acq_rel)) {
      make(&children);
      state.store(2, std::memory_order_release);
      state.notify_all();
      return children;
    }
    while ((s = state.load(std::memory_order_acquire)) != 2) state.wait(s, std::memory_order_acquire);
    return children;
  }
};

PatchHierarchy::PatchHierarchy(const PatchSource& source) : source_(source), flatSlot_(std::make_unique<Slot>()) {
  bounds_.resize(source.size());
  // The root's box must hold every patch before any opens: the flat root opens at once.
  root_.proxy = true;
  root_.id = 0;
  root_.sub = kFlatProxy;
  root_.primitives = uint32_t(std::min<size_t>(source.size(), UINT32_MAX));
  for (const BuildItem& c : open(root_)) root_.box.extend(c.box);
}

PatchHierarchy::PatchHierarchy(const Scene& scene, const PatchSource& source,
                               const std::vector<const CatmullClarkMesh*>& surfaces, bool displacement,
                               MeshClusterCache* cache)
    : scene_(&scene), source_(source), cache_(cache), displacement_(displacement) {
  const size_t n = scene.nodes.size();
  // Patch ids as ScenePatchSource numbers them: mesh instances in node order.
  patchBase_.assign(n, 0);
  std::vector<char> used(scene.meshes.size(), 0);
  uint32_t next = 0;
  for (size_t i = 0; i < n; ++i) {
    const int m = scene.nodes[i].mesh;
    patchBase_[i] = next;
    if (m < 0) continue;
    used[m] = 1;
    const CatmullClarkMesh* s = size_t(m) < surfaces.size() ? surfaces[m] : nullptr;
    next += s ? uint32_t(s->patchCount()) : uint32_t(scene.meshes[m].patches.size());
  }
  if (next != source.size()) throw std::logic_error("PatchHierarchy: the patch source is not the scene's");
  bounds_.resize(next);
  cache->update(scene, surfaces, used);

  // World boxes and patch counts bottom-up (post order from the root).
  displacementPad_.assign(n, Vec3f(0.f));
  nodeBox_.assign(n, Bounds3f());
  nodePatches_.assign(n, 0);
  std::vector<char> reached(n, 0);
  std::vector<std::pair<int, bool>> stack{{Scene::kRoot, false}};
  while (!stack.empty()) {
    auto [i, done] = stack.back();
    stack.pop_back();
    if (!done) {
      if (reached[i]) continue;
      reached[i] = 1;
      stack.push_back({i, true});
      for (int c : scene.nodes[i].children) stack.push_back({c, false});
      continue;
    }
    const SceneNode& node = scene.nodes[i];
    Bounds3f box;
    uint32_t patches = 0;
    for (int c : node.children) {
      box.extend(nodeBox_[c]);
      patches += nodePatches_[c];
    }
    if (node.mesh >= 0) {
      const Material& material = scene.materials[scene.meshes[node.mesh].material];
      if (displacement && material.displacement.kind != Displacement::Kind::None) {
        // An offset of length <= |amplitude| along a unit object normal reaches, along world axis a,
        // at most the length of row a of the linear part (Transform::axisReach); the largest column
        // length (one axis's stretch) falls short under shear.
        displacementPad_[i] = node.world.axisReach() * std::abs(material.displacement.amplitude);
      }
      const MeshClusterCache::Mesh& mc = cache->mesh(node.mesh);
      if (!mc.clusters.empty()) {
        box.extend(clusterBox(uint32_t(i), mc.clusters[0]));
        patches += mc.clusters[0].count;
        clusterTotal_ += mc.clusters.size();
      }
    }
    nodeBox_[i] = box;
    nodePatches_[i] = patches;
  }
  // Mesh nodes the root cannot reach still hold patches: the root opens to them too.
  extraRootChildren_.resize(1);
  for (size_t i = 0; i < n; ++i)
    if (!reached[i] && scene.nodes[i].mesh >= 0) {
      const MeshClusterCache::Mesh& mc = cache->mesh(scene.nodes[i].mesh);
      if (mc.clusters.empty()) continue;
      const SceneNode& node = scene.nodes[i];
      const Material& material = scene.materials[scene.meshes[node.mesh].material];
      if (displacement && material.displacement.kind != Displacement::Kind::None) {
        // An offset of length <= |amplitude| along a unit object normal reaches, along world axis a,
        // at most the length of row a of the linear part (Transform::axisReach); the largest column
        // length (one axis's stretch) falls short under shear.
        displacementPad_[i] = node.world.axisReach() * std::abs(material.displacement.amplitude);
      }
      nodeBox_[i] = clusterBox(uint32_t(i), mc.clusters[0]);
      nodePatches_[i] = mc.clusters[0].count;
      clusterTotal_ += mc.clusters.size();
      nodeBox_[Scene::kRoot].extend(nodeBox_[i]);
      nodePatches_[Scene::kRoot] += nodePatches_[i];
      extraRootChildren_[0].push_back(uint32_t(i));
    }
  nodeSlots_ = std::make_unique<Slot[]>(n);
  clusterSlots_.resize(n);
  root_.proxy = true;
  root_.id = Scene::kRoot;
  root_.sub = kNodeProxy;
  root_.box = nodeBox_[Scene::kRoot];
  root_.primitives = nodePatches_[Scene::kRoot];
}

PatchHierarchy::~PatchHierarchy() = default;

Bounds3f PatchHierarchy::clusterBox(uint32_t node, const MeshClusterCache::Cluster& c) const {
  if (!usable(c.box)) return Bounds3f();
  return padded(scene_->nodes[node].world.bounds(c.box), displacementPad_[node]);
}

void PatchHierarchy::clusterChildren(uint32_t node, int cluster, std::vector<BuildItem>* out) const {
  const MeshClusterCache::Mesh& mc = cache_->mesh(scene_->nodes[node].mesh);
  const MeshClusterCache::Cluster& c = mc.clusters[cluster];
  clustersOpened_.fetch_add(1, std::memory_order_relaxed);
  if (c.left >= 0) {
    for (int k : {c.left, c.right}) {
      BuildItem item;
      item.proxy = true;
      item.id = node;
      item.sub = uint32_t(k);
      item.box = clusterBox(node, mc.clusters[k]);
      item.primitives = mc.clusters[k].count;
      if (usable(item.box)) out->push_back(item);
    }
    return;
  }
  for (uint32_t i = c.first; i < c.first + c.count; ++i) {
    const uint32_t patch = patchBase_[node] + mc.order[i];
    bounds_[patch] = source_.bounds(patch);  // this cluster alone holds the patch: one writer
    BuildItem item;
    item.id = patch;
    item.box = bounds_[patch];
    if (usable(item.box)) out->push_back(item);
  }
  patchesBounded_.fetch_add(c.count, std::memory_order_relaxed);
}

const std::vector<BuildItem>& PatchHierarchy::open(const BuildItem& proxy) const {
  if (proxy.sub == kFlatProxy) {
    return flatSlot_->once([&](std::vector<BuildItem>* out) {
      const size_t n = source_.size();
      tbb::parallel_for(size_t(0), n, [&](size_t p) { bounds_[p] = source_.bounds(p); });
      for (size_t p = 0; p < n; ++p) {
        if (!usable(bounds_[p])) continue;
        BuildItem item;
        item.id = uint32_t(p);
        item.box = bounds_[p];
        out->push_back(item);
      }
      patchesBounded_.fetch_add(n, std::memory_order_relaxed);
    });
  }
  if (proxy.sub == kNodeProxy) {
    const uint32_t i = proxy.id;
    return nodeSlots_[i].once([&](std::vector<BuildItem>* out) {
      nodesOpened_.fetch_add(1, std::memory_order_relaxed);
      const SceneNode& node = scene_->nodes[i];
      auto addNode = [&](uint32_t c) {
        if (nodePatches_[c] == 0 || !usable(nodeBox_[c])) return;
        BuildItem item;
        item.proxy = true;
        item.id = c;
        item.sub = kNodeProxy;
        item.box = nodeBox_[c];
        item.primitives = nodePatches_[c];
        out->push_back(item);
      };
      for (int c : node.children) addNode(uint32_t(c));
      if (i == Scene::kRoot && !extraRootChildren_.empty()) {
        // Unreached mesh nodes open straight to their clusters.
        for (uint32_t c : extraRootChildren_[0]) {
          clusterSlots_[c] = std::make_unique<Slot[]>(cache_->mesh(scene_->nodes[c].mesh).clusters.size());
          BuildItem item;
          item.proxy = true;
          item.id = c;
          item.sub = 0;
          item.box = nodeBox_[c];
          item.primitives = nodePatches_[c];
          out->push_back(item);
        }
      }
      if (node.mesh >= 0 && !cache_->mesh(node.mesh).clusters.empty()) {
        // The instance's root cluster opens with the node (their boxes are the same).
        clusterSlots_[i] = std::make_unique<Slot[]>(cache_->mesh(node.mesh).clusters.size());
        clusterSlots_[i][0].once([&](std::vector<BuildItem>* list) { clusterChildren(i, 0, list); });
        const std::vector<BuildItem>& list = clusterSlots_[i][0].children;
        out->insert(out->end(), list.begin(), list.end());
      }
    });
  }
  const uint32_t node = proxy.id;
  Slot& slot = clusterSlots_[node][proxy.sub];
  return slot.once([&](std::vector<BuildItem>* out) { clusterChildren(node, int(proxy.sub), out); });
}

PatchHierarchy::Stats PatchHierarchy::stats() const {
  Stats s;
  s.sceneNodes = scene_ ? scene_->nodes.size() : 0;
  s.sceneNodesOpened = nodesOpened_.load();
  s.clusters = clusterTotal_;
  s.clustersOpened = clustersOpened_.load();
  s.patches = bounds_.size();
  s.patchesBounded = patchesBounded_.load();
  return s;
}

size_t PatchHierarchy::memoryBytes() const {
  size_t bytes = bounds_.capacity() * sizeof(Bounds3f) + nodeBox_.capacity() * sizeof(Bounds3f);
  bytes += patchBase_.capacity() * 4 + nodePatches_.capacity() * 4 + displacementPad_.capacity() * sizeof(Vec3f);
  return bytes;
}

}  // namespace razor
