#include "razor/scene/scene_file.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <string_view>
#include <tuple>
#include <unordered_set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "razor/core/error.h"
#include "razor/scene/obj_reader.h"

namespace razor {
namespace {

// ordered_json keeps the file's order, so materials are numbered as written and messages list
// keys in the order a reader sees them.
using Json = nlohmann::ordered_json;
namespace fs = std::filesystem;

constexpr size_t kMaxSceneFileBytes = size_t(64) << 20;
constexpr int kMaxJsonDepth = 256;  // about 125 levels of nodes
constexpr int kMaxResolution = 32768;
constexpr int kMaxSamplesPerPixel = 65536;
constexpr int kMaxFrames = 1000000;
constexpr int kMaxRaysPerPoint = 4096;
constexpr int kMaxBounces = 64;
constexpr double kInf = std::numeric_limits<double>::infinity();

const std::vector<std::string> kEffectNames = {
    "soft_shadows", "hard_shadows", "ambient_occlusion", "mirror", "glossy",
    "textures",     "bump",         "displacement",      "depth_of_field"};

std::string member(const std::string& field, std::string_view key) {
  return field.empty() ? std::string(key) : fmt::format("{}.{}", field, key);
}
std::string element(const std::string& field, size_t index) { return fmt::format("{}[{}]", field, index); }

std::string joinQuoted(const std::vector<std::string>& words, const char* lastSeparator) {
  std::string text;
  for (size_t i = 0; i < words.size(); ++i) {
    if (i > 0) text += i + 1 == words.size() ? lastSeparator : ", ";
    text += fmt::format("\"{}\"", words[i]);
  }
  return text;
}

size_t editDistance(std::string_view a, std::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] != b[j - 1])});
      diagonal = above;
    }
  }
  return row[b.size()];
}

// A short picture of a value for messages; containers by type only (they may be huge).
std::string describe(const Json& value) {
  if (value.is_structured()) return value.is_object() ? "an object" : "an array";
  std::string text = value.dump();
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return fmt::format("{} {}", value.type_name(), text);
}

// JSON text ----------------------------------------------------------------------------------

struct TextPosition {
  size_t line = 1, column = 1;
};

// nlohmann reports the 1-based byte offset of the last byte it read.
TextPosition positionOf(const std::string& text, size_t byte) {
  const size_t offset = std::min(byte > 0 ? byte - 1 : 0, text.size());
  TextPosition p;
  p.line = 1 + size_t(std::count(text.begin(), text.begin() + offset, '\n'));
  const size_t lineStart = offset == 0 ? std::string::npos : text.rfind('\n', offset - 1);
  p.column = offset - (lineStart == std::string::npos ? 0 : lineStart + 1) + 1;
  return p;
}

// Keeps nlohmann's description ("syntax error while parsing ...") without its own prefix.
std::string parseErrorDetail(const std::string& what) {
  const size_t column = what.find("column ");
  const size_t colon = what.find(": ", column == std::string::npos ? 0 : column);
  return colon == std::string::npos ? what : what.substr(colon + 2);
}

// Watches the parse. nlohmann keeps the last of two equal keys without a word, so a material
// defined twice would silently lose one: refuse duplicates, naming the field. It also bounds
// the nesting, so nothing later recurses deeply.
class ParseWatcher {
 public:
  explicit ParseWatcher(const std::string& file) : file_(file) {}

  bool operator()(int /*depth*/, nlohmann::json::parse_event_t event, Json& parsed) {
    using Event = nlohmann::json::parse_event_t;
    switch (event) {
      case Event::object_start:
      case Event::array_start: open(event == Event::array_start); break;
      case Event::key: key(parsed.get<std::string>()); break;
      case Event::value: elementDone(); break;
      case Event::object_end:
      case Event::array_end:
        frames_.pop_back();
        elementDone();
        break;
    }
    return true;
  }

 private:
  struct Frame {
    bool isArray = false;
    size_t elements = 0;
    std::string path, key;
    std::unordered_set<std::string> keys;
  };

  std::string childPath() const {
    if (frames_.empty()) return "";
    const Frame& top = frames_.back();
    return top.isArray ? element(top.path, top.elements) : member(top.path, top.key);
  }

  void open(bool isArray) {
    Frame frame;
    frame.isArray = isArray;
    frame.path = childPath();
    if (frames_.size() >= size_t(kMaxJsonDepth))
      throw Error("{}: field '{}': nested deeper than {} levels", file_, frame.path, kMaxJsonDepth);
    frames_.push_back(std::move(frame));
  }

  void key(const std::string& name) {
    Frame& top = frames_.back();
    if (!top.keys.insert(name).second)
      throw Error("{}: field '{}': the key appears twice in one object", file_, member(top.path, name));
    top.key = name;
  }

  void elementDone() {
    if (!frames_.empty() && frames_.back().isArray) ++frames_.back().elements;
  }

  const std::string& file_;
  std::vector<Frame> frames_;
};

std::string readSceneText(const std::string& file) {
  std::error_code ec;
  const auto status = fs::status(file, ec);
  if (!fs::exists(status)) throw Error("{}: cannot open the scene file (it does not exist)", file);
  if (fs::is_directory(status)) throw Error("{}: is a directory, not a scene file", file);
  const auto size = fs::file_size(file, ec);
  if (!ec && size > kMaxSceneFileBytes)
    throw Error("{}: the scene file is {} bytes; more than {} is not a scene description (put geometry in OBJ files)",
                file, size, kMaxSceneFileBytes);
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error("{}: cannot open the scene file", file);
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error("{}: cannot read the scene file", file);
  return std::move(text).str();
}

Json parseSceneText(const std::string& file, const std::string& text) {
  ParseWatcher watcher(file);
  try {
    return Json::parse(text, [&](int depth, nlohmann::json::parse_event_t event, Json& parsed) {
      return watcher(depth, event, parsed);
    });
  } catch (const nlohmann::json::parse_error& e) {
    const TextPosition p = positionOf(text, e.byte);
    throw Error("{}:{}:{}: JSON syntax error: {}", file, p.line, p.column, parseErrorDetail(e.what()));
  } catch (const nlohmann::json::out_of_range& e) {
    // "number overflow parsing '1e400'": find the number in the text for its position.
    const std::string what = e.what();
    const size_t open = what.find('\''), close = what.rfind('\'');
    if (open != std::string::npos && close > open) {
      const std::string number = what.substr(open + 1, close - open - 1);
      const size_t at = text.find(number);
      if (at != std::string::npos) {
        const TextPosition p = positionOf(text, at + 1);
        throw Error("{}:{}:{}: the number {} is too large", file, p.line, p.column, number);
      }
    }
    throw Error("{}: {}", file, what);
  }
}

// Reading ------------------------------------------------------------------------------------

// A value in the document and where it is ("nodes[2].mesh"); value is null when absent.
struct Field {
  const Json* value = nullptr;
  std::string path;

  explicit operator bool() const { return value != nullptr; }
  Field operator[](std::string_view key) const {
    Field f{nullptr, member(path, key)};
    if (value && value->is_object()) {
      auto it = value->find(std::string(key));
      if (it != value->end()) f.value = &*it;
    }
    return f;
  }
  Field operator[](size_t index) const { return {&value->at(index), element(path, index)}; }
};

// An allowed interval for a number; the open flags exclude the ends.
struct Range {
  double low = -kInf, high = kInf;
  bool lowOpen = false, highOpen = false;

  bool contains(double v) const {
    return (lowOpen ? v > low : v >= low) && (highOpen ? v < high : v <= high);
  }
  std::string text() const {
    if (low == -kInf && high == kInf) return "a finite number";
    if (high == kInf) return fmt::format("a number {} {}", lowOpen ? "greater than" : "of at least", low);
    if (low == -kInf) return fmt::format("a number {} {}", highOpen ? "less than" : "of at most", high);
    if (lowOpen || highOpen)
      return fmt::format("a number greater than {}{} and less than {}{}", lowOpen ? "" : "or equal to ", low,
                         highOpen ? "" : "or equal to ", high);
    return fmt::format("a number from {} to {}", low, high);
  }
};

constexpr Range kAnyNumber{};
constexpr Range kNonNegative{0, kInf};
constexpr Range kPositive{0, kInf, true};
constexpr Range kUnit{0, 1};

class SceneReader {
 public:
  explicit SceneReader(const std::string& file)
      : file_(file), directory_(fs::absolute(fs::path(file)).lexically_normal().parent_path()) {}

  Scene read(const Json& document) {
    const Field root{&document, ""};
    if (!document.is_object()) fail(root, "expected the scene as a JSON object {{...}}, got {}", describe(document));
    expectKeys(root, {"name", "frames", "camera", "camera_keys", "film", "render", "materials", "lights", "nodes"});
    scene_.sourcePath = file_;
    scene_.name = root["name"] ? text(root["name"]) : defaultSceneName();
    scene_.frameCount = integer(root["frames"], 1, {1, kMaxFrames});
    if (root["camera"]) scene_.camera = readCamera(root["camera"], Camera(), false);
    if (root["camera_keys"]) readCameraKeys(root["camera_keys"]);
    if (root["film"]) readFilm(root["film"]);
    if (root["render"]) readRender(root["render"]);
    if (root["materials"]) readMaterials(root["materials"]);
    if (root["lights"]) readLights(root["lights"]);
    if (root["nodes"]) forEachElement(root["nodes"], [&](const Field& node) { readNode(node, Scene::kRoot); });
    try {
      scene_.validate();
    } catch (const Error& e) {
      throw Error("{}: {}", file_, e.what());
    }
    scene_.updateWorld();
    return std::move(scene_);
  }

 private:
  template <typename... Args>
  [[noreturn]] void fail(const Field& field, fmt::format_string<Args...> format, Args&&... args) const {
    const std::string message = fmt::format(format, std::forward<Args>(args)...);
    if (field.path.empty()) throw Error("{}: {}", file_, message);
    throw Error("{}: field '{}': {}", file_, field.path, message);
  }

  std::string defaultSceneName() const {
    const fs::path p(file_);
    return p.stem() == "scene" && directory_.has_filename() ? directory_.filename().string() : p.stem().string();
  }

  // Typed values ------------------------------------------------------------------------------

  // Rejects keys the format does not know: a typo must not be ignored silently. "comment" is
  // allowed everywhere, for notes in hand-written files.
  void expectKeys(const Field& f, std::initializer_list<std::string_view> valid) const {
    if (!f.value->is_object()) fail(f, "expected an object {{...}}, got {}", describe(*f.value));
    for (const auto& item : f.value->items()) {
      const std::string& key = item.key();
      if (key == "comment" || std::find(valid.begin(), valid.end(), key) != valid.end()) continue;
      std::vector<std::string> names(valid.begin(), valid.end());
      // Suggest the nearest valid key when the typo is small for the key's length.
      std::string suggestion;
      size_t best = std::min<size_t>(3, key.size() / 2 + 1);
      for (const std::string& name : names)
        if (const size_t d = editDistance(key, name); d < best) {
          best = d;
          suggestion = fmt::format(" (did you mean \"{}\"?)", name);
        }
      fail(f[key], "unknown key{}; valid keys here: {}", suggestion, joinQuoted(names, " and "));
    }
  }

  double number(const Field& f, Range range) const {
    if (!f.value->is_number())
      fail(f, "expected {}, got {}", range.text(), describe(*f.value));
    const double v = f.value->get<double>();
    if (!std::isfinite(float(v)) || !range.contains(v)) fail(f, "expected {}, got {}", range.text(), v);
    return v;
  }
  float number(const Field& f, float fallback, Range range) const {
    return f ? float(number(f, range)) : fallback;
  }

  int integer(const Field& f, int fallback, Range range) const {
    if (!f) return fallback;
    const std::string expected = fmt::format("an integer from {} to {}", range.low, range.high);
    if (!f.value->is_number()) fail(f, "expected {}, got {}", expected, describe(*f.value));
    const double v = f.value->get<double>();
    if (v != std::floor(v) || !range.contains(v)) fail(f, "expected {}, got {}", expected, f.value->dump());
    return int(v);
  }

  bool boolean(const Field& f) const {
    if (!f.value->is_boolean()) fail(f, "expected true or false, got {}", describe(*f.value));
    return f.value->get<bool>();
  }

  std::string text(const Field& f) const {
    if (!f.value->is_string()) fail(f, "expected a string, got {}", describe(*f.value));
    std::string s = f.value->get<std::string>();
    if (s.empty()) fail(f, "expected a non-empty string");
    return s;
  }

  Vec3f vec3(const Field& f, Vec3f fallback, Range range = kAnyNumber) const {
    if (!f) return fallback;
    if (!f.value->is_array() || f.value->size() != 3)
      fail(f, "expected an array of 3 numbers [x, y, z], got {}{}", describe(*f.value),
           f.value->is_array() ? fmt::format(" of {} elements", f.value->size()) : "");
    return {float(number(f[0], range)), float(number(f[1], range)), float(number(f[2], range))};
  }

  Vec3f direction(const Field& f, Vec3f fallback) const {
    const Vec3f v = vec3(f, fallback);
    if (!(length(v) > 0)) fail(f, "expected a non-zero direction");
    return v;
  }

  template <typename T>
  T choice(const Field& f, T fallback, std::initializer_list<std::pair<const char*, T>> options) const {
    if (!f) return fallback;
    std::vector<std::string> names;
    for (const auto& [name, value] : options) {
      if (f.value->is_string() && f.value->get<std::string>() == name) return value;
      names.push_back(name);
    }
    fail(f, "expected {}, got {}", joinQuoted(names, " or "),
         f.value->is_string() ? f.value->dump() : describe(*f.value));
  }

  template <typename Visit>
  void forEachElement(const Field& f, Visit&& visit) const {
    if (!f.value->is_array()) fail(f, "expected an array [...], got {}", describe(*f.value));
    for (size_t i = 0; i < f.value->size(); ++i) visit(f[i]);
  }

  // A file named relative to the scene file; it must exist.
  std::string existingFile(const Field& f) const {
    const std::string name = text(f);
    const fs::path resolved = (directory_ / fs::path(name)).lexically_normal();
    std::error_code ec;
    if (!fs::is_regular_file(resolved, ec)) fail(f, "cannot open '{}' (resolved to {})", name, resolved.string());
    return resolved.string();
  }

  // Sections ----------------------------------------------------------------------------------

  Camera readCamera(const Field& f, const Camera& base, bool isKey) const {
    if (isKey) expectKeys(f, {"frame", "eye", "target", "up", "fov", "aperture", "focus_distance"});
    else expectKeys(f, {"eye", "target", "up", "fov", "aperture", "focus_distance"});
    Camera c = base;
    c.eye = vec3(f["eye"], base.eye);
    c.target = vec3(f["target"], base.target);
    c.up = direction(f["up"], base.up);
    c.fovYDegrees = number(f["fov"], base.fovYDegrees, {0, 180, true, true});
    c.aperture = number(f["aperture"], base.aperture, kNonNegative);
    c.focusDistance = number(f["focus_distance"], base.focusDistance, kNonNegative);
    const Vec3f view = c.target - c.eye;
    if (!(length(view) > 0)) fail(f, "'eye' and 'target' are the same point");
    if (!(length(cross(normalize(view), normalize(c.up))) > 1e-4f))
      fail(f["up"], "is parallel to the view direction (target - eye)");
    return c;
  }

  void readCameraKeys(const Field& f) {
    forEachElement(f, [&](const Field& key) {
      expectKeys(key, {"frame", "eye", "target", "up", "fov", "aperture", "focus_distance"});
      if (!key["frame"]) fail(key, "a camera key needs a 'frame'");
      CameraKey k;
      k.frame = float(number(key["frame"], kAnyNumber));
      if (!scene_.cameraKeys.empty() && !(k.frame > scene_.cameraKeys.back().frame))
        fail(key["frame"], "frames must increase from key to key (the previous key is at {})",
             scene_.cameraKeys.back().frame);
      k.camera = readCamera(key, scene_.camera, true);
      scene_.cameraKeys.push_back(k);
    });
  }

  void readFilm(const Field& f) {
    expectKeys(f, {"width", "height", "spp"});
    Film& film = scene_.film;
    film.width = integer(f["width"], film.width, {1, kMaxResolution});
    film.height = integer(f["height"], film.height, {1, kMaxResolution});
    film.samplesPerPixel = integer(f["spp"], film.samplesPerPixel, {0, kMaxSamplesPerPixel});
  }

  void readRender(const Field& f) {
    expectKeys(f, {"quality", "shadow_rays", "ao_rays", "micropolygon_pixels", "max_depth", "background", "effects"});
    RenderSettings& s = scene_.settings;
    s.quality = choice<std::string>(f["quality"], s.quality, {{"fast", "fast"}, {"balanced", "balanced"}, {"high", "high"}, {"batch", "batch"}});
    s.shadowRays = integer(f["shadow_rays"], s.shadowRays, {0, kMaxRaysPerPoint});
    s.aoRays = integer(f["ao_rays"], s.aoRays, {0, kMaxRaysPerPoint});
    s.micropolygonPixels = number(f["micropolygon_pixels"], s.micropolygonPixels, {0, 1024});
    s.maxDepth = integer(f["max_depth"], s.maxDepth, {0, kMaxBounces});
    s.background = vec3(f["background"], s.background, kNonNegative);
    if (const Field effects = f["effects"]) {
      if (!effects.value->is_object()) fail(effects, "expected an object {{\"soft_shadows\": true, ...}}, got {}", describe(*effects.value));
      for (const auto& item : effects.value->items()) {
        const Field effect = effects[item.key()];
        if (std::find(kEffectNames.begin(), kEffectNames.end(), item.key()) == kEffectNames.end())
          fail(effect, "unknown effect; valid effects: {}", joinQuoted(kEffectNames, " and "));
        s.effects.emplace_back(item.key(), boolean(effect));
      }
    }
  }

  void readMaterials(const Field& f) {
    if (!f.value->is_object())
      fail(f, "expected an object of named materials {{\"name\": {{...}}}}, got {}", describe(*f.value));
    for (const auto& item : f.value->items()) {
      const Field m = f[item.key()];
      if (item.key().empty()) fail(m, "a material needs a non-empty name");
      scene_.addMaterial(readMaterial(m, item.key()));
    }
  }

  Material readMaterial(const Field& f, const std::string& name) const {
    expectKeys(f, {"type", "albedo", "texture", "reflectance", "roughness", "bump_texture", "bump_scale", "displacement"});
    Material m;
    m.name = name;
    m.type = choice(f["type"], MaterialType::Diffuse,
                    {{"diffuse", MaterialType::Diffuse}, {"mirror", MaterialType::Mirror}, {"schlick", MaterialType::Schlick}});
    m.albedo = vec3(f["albedo"], m.albedo, kUnit);
    if (f["texture"]) m.texture = existingFile(f["texture"]);
    m.reflectance = vec3(f["reflectance"], m.reflectance, kUnit);
    m.roughness = number(f["roughness"], m.roughness, kUnit);
    if (f["bump_texture"]) m.bumpTexture = existingFile(f["bump_texture"]);
    m.bumpScale = number(f["bump_scale"], m.bumpScale, kAnyNumber);
    if (f["displacement"]) m.displacement = readDisplacement(f["displacement"]);
    return m;
  }

  Displacement readDisplacement(const Field& f) const {
    expectKeys(f, {"kind", "amplitude", "frequency", "texture"});
    if (!f["kind"]) fail(f, "a displacement needs a 'kind'");
    Displacement d;
    d.kind = choice(f["kind"], Displacement::Kind::None,
                    {{"none", Displacement::Kind::None}, {"waves", Displacement::Kind::Waves},
                     {"noise", Displacement::Kind::Noise}, {"texture", Displacement::Kind::Texture}});
    d.amplitude = number(f["amplitude"], d.amplitude, kAnyNumber);
    d.frequency = number(f["frequency"], d.frequency, kPositive);
    const bool usesTexture = d.kind == Displacement::Kind::Texture;
    if (usesTexture && !f["texture"]) fail(f, "kind \"texture\" needs a 'texture'");
    if (!usesTexture && f["texture"]) fail(f["texture"], "only kind \"texture\" reads a texture");
    if (usesTexture) d.texture = existingFile(f["texture"]);
    return d;
  }

  void readLights(const Field& f) {
    forEachElement(f, [&](const Field& light) {
      if (!light.value->is_object() || !light["type"]) fail(light, "a light needs a 'type': \"quad\" or \"point\"");
      enum class Type { Quad, Point };
      if (choice(light["type"], Type::Quad, {{"quad", Type::Quad}, {"point", Type::Point}}) == Type::Quad) {
        expectKeys(light, {"type", "corner", "edge0", "edge1", "radiance"});
        QuadLight q;
        q.corner = vec3(light["corner"], Vec3f(0.f));
        q.edge0 = vec3(light["edge0"], Vec3f(1, 0, 0));
        q.edge1 = vec3(light["edge1"], Vec3f(0, 0, 1));
        q.radiance = vec3(light["radiance"], Vec3f(1.f), kNonNegative);
        if (!(q.area() > 0)) fail(light, "'edge0' and 'edge1' span no area (zero or parallel)");
        scene_.quadLights.push_back(q);
      } else {
        expectKeys(light, {"type", "position", "intensity"});
        PointLight p;
        p.position = vec3(light["position"], Vec3f(0.f));
        p.intensity = vec3(light["intensity"], Vec3f(1.f), kNonNegative);
        scene_.pointLights.push_back(p);
      }
    });
  }

  // Nodes -------------------------------------------------------------------------------------

  void readNode(const Field& f, int parent) {
    expectKeys(f, {"name", "transform", "matrix", "mesh", "children", "animation", "deformation"});
    const std::string name = f["name"] ? text(f["name"]) : f.path;
    if (auto [it, inserted] = nodePaths_.emplace(name, f.path); !inserted)
      fail(f["name"] ? f["name"] : f, "duplicate node name \"{}\" (also used by {})", name, it->second);
    if (f["transform"] && f["matrix"]) fail(f, "give either 'transform' or 'matrix', not both");
    if (f["animation"] && (f["transform"] || f["matrix"]))
      fail(f["animation"], "the animation replaces the node's transform each frame, so a node takes one of "
                           "them (put the fixed transform on a parent node)");
    if (f["deformation"] && !f["mesh"]) fail(f["deformation"], "a deformation needs a 'mesh' on the same node");

    Transform local;
    if (f["transform"]) local = readTransform(f["transform"]);
    if (f["matrix"]) local = readMatrix(f["matrix"]);
    std::vector<Deformation> deformations;
    if (f["deformation"]) deformations = readDeformations(f["deformation"]);
    const int mesh = f["mesh"] ? meshFor(f["mesh"], deformations) : -1;
    const int node = scene_.addNode(parent, name, local, mesh);
    if (f["animation"]) {
      NodeAnimation animation = readAnimation(f["animation"]);
      animation.node = node;
      scene_.nodes[node].local = animation.at(0);
      scene_.nodeAnimations.push_back(std::move(animation));
    }
    if (f["children"]) forEachElement(f["children"], [&](const Field& child) { readNode(child, node); });
  }

  // translate * rotate * scale, as a keyframe composes them.
  Keyframe readPose(const Field& f) const {
    Keyframe k;
    k.translate = vec3(f["translate"], k.translate);
    if (const Field rotate = f["rotate"]) {
      expectKeys(rotate, {"axis", "degrees"});
      k.rotateAxis = direction(rotate["axis"], k.rotateAxis);
      k.rotateDegrees = number(rotate["degrees"], 0.f, kAnyNumber);
    }
    if (const Field scale = f["scale"]) {
      k.scale = scale.value->is_number() ? Vec3f(float(number(scale, kAnyNumber))) : vec3(scale, k.scale);
      if (k.scale.x == 0 || k.scale.y == 0 || k.scale.z == 0) fail(scale, "a scale of 0 flattens the node; expected non-zero factors");
    }
    return k;
  }

  Transform readTransform(const Field& f) const {
    expectKeys(f, {"translate", "rotate", "scale"});
    return readPose(f).toTransform();
  }

  Transform readMatrix(const Field& f) const {
    if (!f.value->is_array() || f.value->size() != 12)
      fail(f, "expected 12 numbers (a 3x4 matrix, row by row), got {}{}", describe(*f.value),
           f.value->is_array() ? fmt::format(" of {} elements", f.value->size()) : "");
    Transform t;
    for (size_t i = 0; i < 12; ++i) t.m[i / 4][i % 4] = float(number(f[i], kAnyNumber));
    const auto& m = t.m;
    const double det = double(m[0][0]) * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                       double(m[0][1]) * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                       double(m[0][2]) * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if (!(std::abs(det) > 1e-12)) fail(f, "the matrix is singular (its 3x3 part has determinant 0)");
    return t;
  }

  NodeAnimation readAnimation(const Field& f) const {
    NodeAnimation animation;
    forEachElement(f, [&](const Field& key) {
      expectKeys(key, {"frame", "translate", "rotate", "scale"});
      if (!key["frame"]) fail(key, "a keyframe needs a 'frame'");
      Keyframe k = readPose(key);
      k.frame = float(number(key["frame"], kAnyNumber));
      if (!animation.keys.empty() && !(k.frame > animation.keys.back().frame))
        fail(key["frame"], "frames must increase from key to key (the previous key is at {})", animation.keys.back().frame);
      animation.keys.push_back(k);
    });
    if (animation.keys.empty()) fail(f, "an animation needs at least one keyframe");
    return animation;
  }

  std::vector<Deformation> readDeformations(const Field& f) const {
    std::vector<Deformation> list;
    if (f.value->is_array()) forEachElement(f, [&](const Field& d) { list.push_back(readDeformation(d)); });
    else list.push_back(readDeformation(f));
    return list;
  }

  Deformation readDeformation(const Field& f) const {
    expectKeys(f, {"kind", "axis", "amplitude", "wavelength", "speed"});
    if (!f["kind"]) fail(f, "a deformation needs a 'kind': \"wave\" or \"bend\"");
    Deformation d;
    d.kind = choice(f["kind"], Deformation::Kind::Wave, {{"wave", Deformation::Kind::Wave}, {"bend", Deformation::Kind::Bend}});
    d.axis = direction(f["axis"], d.axis);
    d.amplitude = number(f["amplitude"], d.amplitude, kAnyNumber);
    d.wavelength = number(f["wavelength"], d.wavelength, kPositive);
    d.speed = number(f["speed"], d.speed, kAnyNumber);
    return d;
  }

  // Meshes ------------------------------------------------------------------------------------

  static std::string deformationKey(const std::vector<Deformation>& list) {
    std::string key;
    for (const Deformation& d : list)
      key += fmt::format("{}:{},{},{}:{}:{}:{};", int(d.kind), d.axis.x, d.axis.y, d.axis.z, d.amplitude,
                         d.wavelength, d.speed);
    return key;
  }

  int materialFor(const Field& f) {
    const std::string name = f ? text(f) : "default";
    for (size_t i = 0; i < scene_.materials.size(); ++i)
      if (scene_.materials[i].name == name) return int(i);
    if (!f) {  // the implicit default: diffuse, albedo 0.5
      Material fallback;
      fallback.name = name;
      return scene_.addMaterial(fallback);
    }
    std::vector<std::string> names;
    for (const Material& m : scene_.materials) names.push_back(m.name);
    fail(f, "unknown material \"{}\" ({})", name,
         names.empty() ? std::string("the file defines no materials") : "defined: " + joinQuoted(names, " and "));
  }

  // Nodes share a Mesh when file, scheme, material and deformations agree; the file is read
  // once per scheme whatever else differs.
  int meshFor(const Field& f, const std::vector<Deformation>& deformations) {
    expectKeys(f, {"file", "scheme", "material"});
    if (!f["file"]) fail(f, "a mesh needs a 'file' (an OBJ file relative to the scene file)");
    const std::string file = existingFile(f["file"]);
    const SubdivisionScheme scheme = choice(f["scheme"], SubdivisionScheme::Bilinear,
                                            {{"bilinear", SubdivisionScheme::Bilinear},
                                             {"catmull-clark", SubdivisionScheme::CatmullClark}});
    const int material = materialFor(f["material"]);
    const auto key = std::make_tuple(file, int(scheme), material, deformationKey(deformations));
    if (auto it = meshByKey_.find(key); it != meshByKey_.end()) return it->second;

    const auto cageKey = std::make_pair(file, int(scheme));
    auto cage = cages_.find(cageKey);
    if (cage == cages_.end()) {
      try {
        cage = cages_.emplace(cageKey, readObj(file, scheme, fs::path(file).stem().string())).first;
      } catch (const Error& e) {
        fail(f["file"], "{}", e.what());
      }
    }
    Mesh mesh = cage->second;
    mesh.material = material;
    const int uses = ++meshNameUses_[mesh.name];
    if (uses > 1) mesh.name = fmt::format("{}#{}", mesh.name, uses);
    const int index = scene_.addMesh(std::move(mesh));
    for (Deformation d : deformations) {
      d.mesh = index;
      scene_.deformations.push_back(d);
    }
    meshByKey_.emplace(key, index);
    return index;
  }

  const std::string& file_;
  const fs::path directory_;
  Scene scene_;
  std::map<std::string, std::string> nodePaths_;  // node name -> field that defined it
  std::map<std::pair<std::string, int>, Mesh> cages_;
  std::map<std::tuple<std::string, int, int, std::string>, int> meshByKey_;
  std::map<std::string, int> meshNameUses_;
};

// Writing ------------------------------------------------------------------------------------

// The shortest decimal that reads back as the same float: 0.1f is written 0.1, not
// 0.10000000149011612.
double shortest(float v) { return std::strtod(fmt::format("{}", v).c_str(), nullptr); }

Json toJson(Vec3f v) { return Json::array({shortest(v.x), shortest(v.y), shortest(v.z)}); }

// Names a file or a scene needs unique and non-empty.
class UniqueNames {
 public:
  std::string take(std::string wanted, const std::string& fallback) {
    if (wanted.empty()) wanted = fallback;
    std::string name = wanted;
    for (int n = 2; !used_.insert(name).second; ++n) name = fmt::format("{}_{}", wanted, n);
    return name;
  }

 private:
  std::set<std::string> used_;
};

std::string fileStem(const std::string& meshName) {
  std::string stem;
  for (char c : meshName) stem += std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' ? c : '_';
  return stem;
}

// nlohmann's indented dump puts every number on a line of its own; this keeps arrays of
// numbers (vectors, matrices) on one line, as a person writes them.
void appendIndented(const Json& j, int indent, std::string& out) {
  const std::string inner(size_t(indent + 2), ' ');
  const bool flat = j.is_array() && std::none_of(j.begin(), j.end(), [](const Json& e) { return e.is_structured(); });
  if (!j.is_structured() || j.empty() || flat) {
    if (!flat || j.empty()) {
      out += j.dump();
      return;
    }
    out += "[";
    for (size_t i = 0; i < j.size(); ++i) out += (i ? ", " : "") + j[i].dump();
    out += "]";
    return;
  }
  out += j.is_object() ? "{\n" : "[\n";
  size_t i = 0;
  for (const auto& item : j.items()) {
    out += inner;
    if (j.is_object()) out += Json(item.key()).dump() + ": ";
    appendIndented(item.value(), indent + 2, out);
    out += ++i < j.size() ? ",\n" : "\n";
  }
  out += std::string(size_t(indent), ' ') + (j.is_object() ? "}" : "]");
}

class SceneWriter {
 public:
  SceneWriter(const Scene& scene, const fs::path& directory) : scene_(scene), directory_(directory) {}

  Json write() {
    Json j;
    j["name"] = scene_.name;
    j["frames"] = scene_.frameCount;
    j["camera"] = cameraJson(scene_.camera);
    for (const CameraKey& key : scene_.cameraKeys) {
      Json k = Json::object({{"frame", shortest(key.frame)}});
      k.update(cameraJson(key.camera));
      j["camera_keys"].push_back(std::move(k));
    }
    j["film"] = {{"width", scene_.film.width}, {"height", scene_.film.height}, {"spp", scene_.film.samplesPerPixel}};
    j["render"] = renderJson(scene_.settings);
    j["materials"] = materialsJson();
    j["lights"] = lightsJson();
    j["nodes"] = Json::array();
    const SceneNode& root = scene_.nodes[Scene::kRoot];
    // A root with a transform or a mesh of its own becomes a node (the file's root has neither).
    if (!root.local.isIdentity() || root.mesh >= 0) j["nodes"].push_back(nodeJson(Scene::kRoot));
    else for (int child : root.children) j["nodes"].push_back(nodeJson(child));
    return j;
  }

 private:
  static Json cameraJson(const Camera& c) {
    return {{"eye", toJson(c.eye)}, {"target", toJson(c.target)}, {"up", toJson(c.up)},
            {"fov", shortest(c.fovYDegrees)}, {"aperture", shortest(c.aperture)},
            {"focus_distance", shortest(c.focusDistance)}};
  }

  static Json renderJson(const RenderSettings& s) {
    Json j = {{"quality", s.quality}, {"shadow_rays", s.shadowRays}, {"ao_rays", s.aoRays},
              {"micropolygon_pixels", shortest(s.micropolygonPixels)}, {"max_depth", s.maxDepth},
              {"background", toJson(s.background)}};
    j["effects"] = Json::object();
    for (const auto& [name, on] : s.effects) j["effects"][name] = on;
    return j;
  }

  std::string relativePath(const std::string& file) const {
    const fs::path absolute = fs::absolute(fs::path(file)).lexically_normal();
    const fs::path relative = absolute.lexically_relative(fs::absolute(directory_).lexically_normal());
    return relative.empty() ? absolute.string() : relative.generic_string();
  }

  Json materialsJson() {
    Json j = Json::object();
    UniqueNames names;
    for (size_t i = 0; i < scene_.materials.size(); ++i) {
      const Material& m = scene_.materials[i];
      materialNames_.push_back(names.take(m.name, fmt::format("material_{}", i)));
      Json mj = {{"type", materialTypeName(m.type)}, {"albedo", toJson(m.albedo)},
                 {"reflectance", toJson(m.reflectance)}, {"roughness", shortest(m.roughness)},
                 {"bump_scale", shortest(m.bumpScale)}};
      if (!m.texture.empty()) mj["texture"] = relativePath(m.texture);
      if (!m.bumpTexture.empty()) mj["bump_texture"] = relativePath(m.bumpTexture);
      if (m.displacement.kind != Displacement::Kind::None) mj["displacement"] = displacementJson(m.displacement);
      j[materialNames_.back()] = std::move(mj);
    }
    return j;
  }

  Json displacementJson(const Displacement& d) const {
    const char* kinds[] = {"none", "waves", "noise", "texture"};
    Json j = {{"kind", kinds[int(d.kind)]}, {"amplitude", shortest(d.amplitude)}, {"frequency", shortest(d.frequency)}};
    if (d.kind == Displacement::Kind::Texture) j["texture"] = relativePath(d.texture);
    return j;
  }

  Json lightsJson() const {
    Json j = Json::array();
    for (const QuadLight& q : scene_.quadLights)
      j.push_back({{"type", "quad"}, {"corner", toJson(q.corner)}, {"edge0", toJson(q.edge0)},
                   {"edge1", toJson(q.edge1)}, {"radiance", toJson(q.radiance)}});
    for (const PointLight& p : scene_.pointLights)
      j.push_back({{"type", "point"}, {"position", toJson(p.position)}, {"intensity", toJson(p.intensity)}});
    return j;
  }

  Json nodeJson(int index) {
    const SceneNode& node = scene_.nodes[index];
    Json j;
    j["name"] = nodeNames_.take(node.name, fmt::format("node_{}", index));
    const NodeAnimation* animation = nullptr;
    for (const NodeAnimation& a : scene_.nodeAnimations)  // the last one wins, as in Scene::animate
      if (a.node == index) animation = &a;
    if (!animation && !node.local.isIdentity()) {
      Json matrix = Json::array();
      for (const auto& row : node.local.m)
        for (float v : row) matrix.push_back(shortest(v));
      j["matrix"] = std::move(matrix);
    }
    if (node.mesh >= 0) {
      const Mesh& mesh = scene_.meshes[node.mesh];
      j["mesh"] = {{"file", meshFile(node.mesh)}, {"scheme", schemeName(mesh.scheme)},
                   {"material", materialNames_.at(mesh.material)}};
      Json deformations = Json::array();
      for (const Deformation& d : scene_.deformations)
        if (d.mesh == node.mesh) deformations.push_back(deformationJson(d));
      if (deformations.size() == 1) j["deformation"] = deformations[0];
      if (deformations.size() > 1) j["deformation"] = std::move(deformations);
    }
    if (animation)
      for (const Keyframe& k : animation->keys)
        j["animation"].push_back({{"frame", shortest(k.frame)}, {"translate", toJson(k.translate)},
                                  {"rotate", {{"axis", toJson(k.rotateAxis)}, {"degrees", shortest(k.rotateDegrees)}}},
                                  {"scale", toJson(k.scale)}});
    for (int child : node.children) j["children"].push_back(nodeJson(child));
    return j;
  }

  static Json deformationJson(const Deformation& d) {
    return {{"kind", d.kind == Deformation::Kind::Wave ? "wave" : "bend"}, {"axis", toJson(d.axis)},
            {"amplitude", shortest(d.amplitude)}, {"wavelength", shortest(d.wavelength)}, {"speed", shortest(d.speed)}};
  }

  // Each mesh a node uses is written once, the first time a node names it.
  std::string meshFile(int mesh) {
    if (auto it = meshFiles_.find(mesh); it != meshFiles_.end()) return it->second;
    const std::string file = fileNames_.take(fileStem(scene_.meshes[mesh].name), "mesh") + ".obj";
    writeObj(scene_.meshes[mesh], (directory_ / file).string());
    return meshFiles_[mesh] = file;
  }

  const Scene& scene_;
  const fs::path directory_;
  std::vector<std::string> materialNames_;
  UniqueNames nodeNames_, fileNames_;
  std::map<int, std::string> meshFiles_;
};

}  // namespace

Scene loadSceneFile(const std::string& path) {
  const std::string text = readSceneText(path);
  const Json document = parseSceneText(path, text);
  return SceneReader(path).read(document);
}

void saveSceneFile(const Scene& scene, const std::string& directory) {
  scene.validate();
  std::error_code ec;
  fs::create_directories(directory, ec);
  if (ec) throw Error("{}: cannot create the directory ({})", directory, ec.message());
  const Json document = SceneWriter(scene, directory).write();
  const fs::path file = fs::path(directory) / "scene.json";
  std::ofstream out(file, std::ios::binary);
  std::string text;
  appendIndented(document, 0, text);
  out << text << "\n";
  out.close();
  if (!out) throw Error("{}: cannot write the file", file.string());
}

}  // namespace razor
