#include "razor/scene/obj_reader.h"

#include <tiny_obj_loader.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <string_view>
#include <unordered_set>

#include <fmt/format.h>

#include "razor/core/error.h"

namespace razor {
namespace {

// A tag may declare at most this many values of each kind; the scan checks the declared count
// against the values on the line, so a lying count costs nothing.
constexpr long long kMaxTagValues = 1 << 24;

template <typename... Args>
[[noreturn]] void failAt(const std::string& path, int line, fmt::format_string<Args...> format,
                         Args&&... args) {
  throw Error("{}:{}: {}", path, line, fmt::format(format, std::forward<Args>(args)...));
}

// Reading the text ---------------------------------------------------------------------------

std::string readWholeFile(const std::string& path) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) throw Error("{}: cannot open the file (it does not exist)", path);
  if (std::filesystem::is_directory(status)) throw Error("{}: is a directory, not an OBJ file", path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("{}: cannot open the file ({})", path, std::strerror(errno));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error("{}: cannot read the file", path);
  std::string result = std::move(text).str();
  // tinyobjloader stops a line at a NUL and the scan would not: refuse binary data outright.
  if (result.find('\0') != std::string::npos) throw Error("{}: contains NUL bytes; an OBJ file is text", path);
  return result;
}

// Calls visit(lineNumber, line) for every line. Lines end at "\n", "\r\n" or "\r", as in
// tinyobjloader's safeGetline, so both number lines alike.
template <typename Visit>
void forEachLine(std::string_view text, Visit&& visit) {
  int lineNumber = 0;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find_first_of("\r\n", start);
    if (end == std::string_view::npos) end = text.size();
    visit(++lineNumber, text.substr(start, end - start));
    start = end + 1;
    if (end + 1 < text.size() && text[end] == '\r' && text[end + 1] == '\n') ++start;
  }
}

// Splits at spaces and tabs (the only separators tinyobjloader knows).
std::vector<std::string_view> splitTokens(std::string_view line) {
  std::vector<std::string_view> tokens;
  size_t start = 0;
  while (true) {
    start = line.find_first_not_of(" \t", start);
    if (start == std::string_view::npos) break;
    size_t end = line.find_first_of(" \t", start);
    if (end == std::string_view::npos) end = line.size();
    tokens.push_back(line.substr(start, end - start));
    start = end;
  }
  return tokens;
}

std::optional<long long> parseInteger(std::string_view s) {
  if (!s.empty() && s[0] == '+') s.remove_prefix(1);
  long long value = 0;
  auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  if (ec != std::errc() || end != s.data() + s.size() || s.empty()) return std::nullopt;
  return value;
}

// A number that stays finite in single precision; "nan", "inf", "1e39" and "x" do not.
std::optional<float> parseFiniteFloat(std::string_view s) {
  if (!s.empty() && s[0] == '+') s.remove_prefix(1);
  double value = 0;
  auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  if (ec != std::errc() || end != s.data() + s.size() || s.empty()) return std::nullopt;
  if (!std::isfinite(float(value))) return std::nullopt;
  return float(value);
}

// The scan -----------------------------------------------------------------------------------

struct ScannedFace {
  int line;
  int size;
};

// The largest index a face uses into one list, and where, to check once the list is complete
// (OBJ faces may name vertices defined further down).
struct IndexUse {
  long long largest = 0;
  int line = 0;
};

struct ObjScan {
  int vertexCount = 0, texcoordCount = 0, normalCount = 0;
  std::vector<ScannedFace> faces;
  std::vector<MeshTag> tags;
  IndexUse vertexUse, texcoordUse, normalUse;
};

class ObjScanner {
 public:
  explicit ObjScanner(const std::string& path) : path_(path) {}

  ObjScan scan(std::string_view text) {
    forEachLine(text, [&](int line, std::string_view content) { scanLine(line, content); });
    checkLargest(scan_.vertexUse, scan_.vertexCount, "face index", "vertices");
    checkLargest(scan_.texcoordUse, scan_.texcoordCount, "texture coordinate index", "texture coordinates");
    checkLargest(scan_.normalUse, scan_.normalCount, "normal index", "normals");
    return std::move(scan_);
  }

 private:
  void scanLine(int line, std::string_view content) {
    line_ = line;
    std::vector<std::string_view> tokens = splitTokens(content);
    if (tokens.empty() || tokens[0][0] == '#') return;
    const std::string_view keyword = tokens[0];
    if (keyword == "v") {
      checkCoordinates(tokens, 3, 7, "vertex");
      ++scan_.vertexCount;
    } else if (keyword == "vt") {
      checkCoordinates(tokens, 1, 3, "texture");
      ++scan_.texcoordCount;
    } else if (keyword == "vn") {
      checkCoordinates(tokens, 3, 3, "normal");
      ++scan_.normalCount;
    } else if (keyword == "f") {
      scanFace(tokens);
    } else if (keyword == "t") {
      scanTag(tokens);
    } else if (keyword == "vw") {
      scanSkinWeights(tokens);
    }
  }

  // `vw vertex joint weight ...` (tinyobjloader's skin weights, unused here): tinyobjloader
  // converts the vertex and joint numbers to int unchecked, so they must fit one. It reads every
  // token of the line as a number, a `#` comment's included (the fuzzer's
  // obj_reader-crash-b7c226e9... reproducer: "vw #no 1e39-x." gave joint int(inf)), so no token
  // may be anything else.
  void scanSkinWeights(const std::vector<std::string_view>& tokens) {
    for (size_t k = 1; k < tokens.size(); ++k) {
      const std::optional<float> value = parseFiniteFloat(tokens[k]);
      if (!value) failAt(path_, line_, "`vw` value '{}' is not a finite number", tokens[k]);
      const bool isIndex = k == 1 || k % 2 == 0;  // vertex, then joint/weight pairs
      if (isIndex && !(std::abs(double(*value)) < 2147483647.0))
        failAt(path_, line_, "`vw` index '{}' is out of range", tokens[k]);
    }
  }

  // Checks the `needed` numbers and any optional ones up to `most` (w, or a vertex colour);
  // a trailing `# comment` ends the line.
  void checkCoordinates(const std::vector<std::string_view>& tokens, size_t needed, size_t most, const char* what) {
    size_t present = 0;
    while (present + 1 < tokens.size() && present < most && tokens[present + 1][0] != '#') ++present;
    if (present < needed)
      failAt(path_, line_, "`{}` needs {} coordinates, this line has {}", tokens[0], needed, present);
    for (size_t k = 1; k <= present; ++k)
      if (!parseFiniteFloat(tokens[k]))
        failAt(path_, line_, "{} coordinate '{}' is not a finite number", what, tokens[k]);
  }

  void scanFace(const std::vector<std::string_view>& tokens) {
    const size_t size = tokens.size() - 1;
    if (size < 3) failAt(path_, line_, "a face needs at least 3 vertices, this one has {}", size);
    if (size > size_t(kMaxFaceVertices))
      failAt(path_, line_, "a face of {} vertices is over the limit of {} (OpenSubdiv's largest face)", size,
             kMaxFaceVertices);
    for (size_t k = 1; k < tokens.size(); ++k) {
      std::string_view parts[3];
      splitCorner(tokens[k], parts);
      checkIndex(parts[0], scan_.vertexCount, scan_.vertexUse, "face index", "vertices");
      if (!parts[1].empty())
        checkIndex(parts[1], scan_.texcoordCount, scan_.texcoordUse, "texture coordinate index", "texture coordinates");
      if (!parts[2].empty())
        checkIndex(parts[2], scan_.normalCount, scan_.normalUse, "normal index", "normals");
    }
    scan_.faces.push_back({line_, int(size)});
  }

  // A face corner is "v", "v/vt", "v//vn" or "v/vt/vn".
  void splitCorner(std::string_view corner, std::string_view parts[3]) {
    const std::string_view whole = corner;
    int count = 0;
    while (true) {
      const size_t slash = corner.find('/');
      if (count == 3) failAt(path_, line_, "face corner '{}' has more than 3 indices", whole);
      parts[count++] = corner.substr(0, slash);
      if (slash == std::string_view::npos) break;
      corner.remove_prefix(slash + 1);
    }
    const bool malformed = parts[0].empty() || (count == 2 && parts[1].empty()) || (count == 3 && parts[2].empty());
    if (malformed) failAt(path_, line_, "face corner '{}' is malformed (expected v, v/vt, v//vn or v/vt/vn)", whole);
  }

  void checkIndex(std::string_view text, int countSoFar, IndexUse& use, const char* what, const char* list) {
    std::optional<long long> index = parseInteger(text);
    if (!index) failAt(path_, line_, "{} '{}' is not an integer", what, text);
    if (*index == 0) failAt(path_, line_, "{} 0 is invalid (OBJ indices start at 1)", what);
    if (*index > std::numeric_limits<int>::max() || *index < -std::numeric_limits<int>::max())
      failAt(path_, line_, "{} {} is out of range", what, *index);
    if (*index < 0 && countSoFar + *index < 0)
      failAt(path_, line_, "relative {} {} points before the first of the {} {} so far", what, *index,
             countSoFar, list);
    if (*index > use.largest) use = {*index, line_};
  }

  void checkLargest(const IndexUse& use, int count, const char* what, const char* list) {
    if (use.largest > count)
      failAt(path_, use.line, "{} {} is out of range (the file has {} {})", what, use.largest, count, list);
  }

  // `t NAME nints/nfloats/nstrings values...`; a trailing `# comment` is allowed.
  void scanTag(std::vector<std::string_view> tokens) {
    for (size_t k = 1; k < tokens.size(); ++k)
      if (tokens[k][0] == '#') { tokens.resize(k); break; }
    if (tokens.size() < 2) failAt(path_, line_, "a `t` tag needs a name");
    MeshTag tag;
    tag.name = std::string(tokens[1]);
    tag.line = line_;
    long long counts[3] = {0, 0, 0};
    if (tokens.size() > 2) parseTagCounts(tag.name, tokens[2], counts);
    const size_t declared = size_t(counts[0] + counts[1] + counts[2]);
    const size_t present = tokens.size() > 3 ? tokens.size() - 3 : 0;
    if (declared != present)
      failAt(path_, line_, "tag '{}' declares {}/{}/{} ({} values) but the line has {}", tag.name,
             counts[0], counts[1], counts[2], declared, present);
    size_t next = 3;
    for (long long i = 0; i < counts[0]; ++i, ++next) {
      std::optional<long long> v = parseInteger(tokens[next]);
      if (!v || *v < std::numeric_limits<int>::min() || *v > std::numeric_limits<int>::max())
        failAt(path_, line_, "tag '{}': '{}' is not an integer", tag.name, tokens[next]);
      tag.ints.push_back(int(*v));
    }
    for (long long i = 0; i < counts[1]; ++i, ++next) {
      std::optional<float> v = parseFiniteFloat(tokens[next]);
      if (!v) failAt(path_, line_, "tag '{}': '{}' is not a finite number", tag.name, tokens[next]);
      tag.floats.push_back(*v);
    }
    for (long long i = 0; i < counts[2]; ++i, ++next) tag.strings.emplace_back(tokens[next]);
    scan_.tags.push_back(std::move(tag));
  }

  void parseTagCounts(const std::string& name, std::string_view text, long long counts[3]) {
    std::string_view rest = text;
    for (int k = 0; k < 3; ++k) {
      size_t slash = rest.find('/');
      if ((k < 2) == (slash == std::string_view::npos))
        failAt(path_, line_, "tag '{}': counts '{}' must read NINTS/NFLOATS/NSTRINGS, e.g. 2/1/0", name, text);
      std::optional<long long> count = parseInteger(rest.substr(0, slash));
      if (!count || *count < 0 || *count > kMaxTagValues)
        failAt(path_, line_, "tag '{}': counts '{}' must be 3 integers from 0 to {}", name, text, kMaxTagValues);
      counts[k] = *count;
      rest = slash == std::string_view::npos ? std::string_view() : rest.substr(slash + 1);
    }
  }

  const std::string& path_;
  int line_ = 0;
  ObjScan scan_;
};

// tinyobjloader ------------------------------------------------------------------------------

// Its warnings about materials and group names are harmless here (materials come from the
// scene file); any other warning is about the geometry and becomes an error.
void checkWarnings(const std::string& path, const std::string& warnings) {
  std::istringstream lines(warnings);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.empty() || line == "." || line.find("material") != std::string::npos ||
        line.find("mtl") != std::string::npos || line.find("group name") != std::string::npos)
      continue;
    throw Error("{}: {}", path, line);
  }
}

// tinyobjloader's errors name the line as "line N"; move it to the front like ours.
[[noreturn]] void failFromLoader(const std::string& path, std::string message) {
  while (!message.empty() && (message.back() == '\n' || message.back() == ' ')) message.pop_back();
  const size_t at = message.find("line ");
  if (at != std::string::npos) {
    int line = 0;
    const char* begin = message.c_str() + at + 5;
    auto [end, ec] = std::from_chars(begin, message.c_str() + message.size(), line);
    if (ec == std::errc() && end != begin) failAt(path, line, "{}", message);
  }
  throw Error("{}: {}", path, message.empty() ? "tinyobjloader could not read the file" : message);
}

struct LoadedObj {
  tinyobj::attrib_t attrib;
  std::vector<tinyobj::index_t> corners;  // all shapes, in file order
};

LoadedObj loadWithTinyObj(const std::string& path, const std::string& text) {
  LoadedObj obj;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
  std::string warnings, errors;
  std::istringstream in(text);
  const bool triangulate = false;  // quads and n-gons are base patches as written
  const bool ok = tinyobj::LoadObj(&obj.attrib, &shapes, &materials, &warnings, &errors, &in,
                                   /*readMatFn=*/nullptr, triangulate);
  if (!ok || !errors.empty()) failFromLoader(path, errors);
  checkWarnings(path, warnings);
  for (const tinyobj::shape_t& shape : shapes)
    obj.corners.insert(obj.corners.end(), shape.mesh.indices.begin(), shape.mesh.indices.end());
  return obj;
}

// Tags ---------------------------------------------------------------------------------------

struct Topology {
  int vertexCount;
  int faceCount;
  std::unordered_set<uint64_t> edges;  // undirected, low index in the high bits
};

uint64_t edgeKey(int a, int b) {
  return (uint64_t(uint32_t(std::min(a, b))) << 32) | uint32_t(std::max(a, b));
}

Topology topologyOf(const Mesh& mesh) {
  Topology topology{int(mesh.restPositions.size()), int(mesh.faceVertexCounts.size()), {}};
  size_t offset = 0;
  for (int n : mesh.faceVertexCounts) {
    for (int k = 0; k < n; ++k)
      topology.edges.insert(edgeKey(mesh.faceVertexIndices[offset + k], mesh.faceVertexIndices[offset + (k + 1) % n]));
    offset += n;
  }
  return topology;
}

// Checks the tags OpenSubdiv reads (far_utils.h of its regression suite) the way it reads them;
// other tags (hierarchical edits and the like) are kept unchecked.
void checkTag(const std::string& path, const MeshTag& tag, const Topology& topology) {
  auto need = [&](bool ok, const char* expected) {
    if (!ok) failAt(path, tag.line, "tag '{}' needs {}", tag.name, expected);
  };
  auto checkVertex = [&](int v) {
    if (v < 0 || v >= topology.vertexCount)
      failAt(path, tag.line, "tag '{}': vertex {} is out of range (0-based; the file has {} vertices)",
             tag.name, v, topology.vertexCount);
  };
  const size_t ni = tag.ints.size(), nf = tag.floats.size();
  if (tag.name == "crease") {
    need(ni >= 2 && ni % 2 == 0, "pairs of vertex indices (an even count of ints)");
    need(nf == 1 || nf == ni / 2, "one sharpness for all edges or one per edge");
    for (size_t k = 0; k + 1 < ni; k += 2) {
      checkVertex(tag.ints[k]);
      checkVertex(tag.ints[k + 1]);
      if (!topology.edges.count(edgeKey(tag.ints[k], tag.ints[k + 1])))
        failAt(path, tag.line, "tag 'crease': vertices {} and {} share no edge", tag.ints[k], tag.ints[k + 1]);
    }
  } else if (tag.name == "corner") {
    need(ni >= 1, "at least one vertex index");
    need(nf == 1 || nf == ni, "one sharpness for all vertices or one per vertex");
    for (int v : tag.ints) checkVertex(v);
  } else if (tag.name == "hole") {
    need(ni >= 1, "at least one face index");
    for (int f : tag.ints)
      if (f < 0 || f >= topology.faceCount)
        failAt(path, tag.line, "tag 'hole': face {} is out of range (0-based; the file has {} faces)", f,
               topology.faceCount);
  } else if (tag.name == "interpolateboundary") {
    need(ni == 1 && tag.ints[0] >= 0 && tag.ints[0] <= 2, "one int: 0 (none), 1 (edge and corner) or 2 (edge only)");
  } else if (tag.name == "facevaryinginterpolateboundary") {
    need(ni == 1 && tag.ints[0] >= 0 && tag.ints[0] <= 5, "one int from 0 to 5");
  } else if (tag.name == "creasemethod") {
    need(tag.strings.size() == 1 && (tag.strings[0] == "normal" || tag.strings[0] == "chaikin"),
         "one string: normal or chaikin");
  } else if (tag.name == "smoothtriangles") {
    need(tag.strings.size() == 1 && (tag.strings[0] == "catmark" || tag.strings[0] == "smooth"),
         "one string: catmark or smooth");
  }
}

// Assembling the mesh ------------------------------------------------------------------------

// The scan and tinyobjloader read the same text; they must agree face by face, or the lines the
// messages give would be wrong.
void checkAgreement(const std::string& path, const ObjScan& scan, const LoadedObj& obj) {
  size_t scannedCorners = 0;
  for (const ScannedFace& f : scan.faces) scannedCorners += size_t(f.size);
  if (scannedCorners != obj.corners.size() || size_t(scan.vertexCount) * 3 != obj.attrib.vertices.size())
    throw Error("{}: tinyobjloader read {} vertices and {} face corners, the file has {} and {}", path,
                obj.attrib.vertices.size() / 3, obj.corners.size(), scan.vertexCount, scannedCorners);
}

void fillCage(const std::string& path, const ObjScan& scan, const LoadedObj& obj, Mesh& mesh) {
  const std::vector<float>& v = obj.attrib.vertices;
  mesh.restPositions.reserve(v.size() / 3);
  for (size_t i = 0; i + 2 < v.size(); i += 3) mesh.restPositions.push_back({v[i], v[i + 1], v[i + 2]});
  // tinyobjloader stores face sizes in a byte; the scan's sizes are exact.
  size_t corner = 0;
  bool everyCornerHasUv = true;
  for (const ScannedFace& face : scan.faces) {
    mesh.faceVertexCounts.push_back(face.size);
    for (int k = 0; k < face.size; ++k, ++corner) {
      const tinyobj::index_t& index = obj.corners[corner];
      if (index.vertex_index < 0 || index.vertex_index >= scan.vertexCount)
        failAt(path, face.line, "face index {} is out of range (the file has {} vertices)",
               index.vertex_index + 1, scan.vertexCount);
      mesh.faceVertexIndices.push_back(index.vertex_index);
      everyCornerHasUv = everyCornerHasUv && index.texcoord_index >= 0;
      mesh.faceUvIndices.push_back(index.texcoord_index);
    }
  }
  if (!everyCornerHasUv || obj.attrib.texcoords.empty()) {
    mesh.faceUvIndices.clear();
    return;
  }
  const std::vector<float>& t = obj.attrib.texcoords;
  for (size_t i = 0; i + 1 < t.size(); i += 2) mesh.uvs.push_back({t[i], t[i + 1]});
}

}  // namespace

Mesh readObj(const std::string& path, SubdivisionScheme scheme, const std::string& meshName) {
  const std::string text = readWholeFile(path);
  ObjScan scan = ObjScanner(path).scan(text);
  if (scan.faces.empty()) throw Error("{}: the file has no faces (a mesh needs at least one `f` line)", path);
  const LoadedObj obj = loadWithTinyObj(path, text);
  checkAgreement(path, scan, obj);

  Mesh mesh;
  mesh.name = meshName;
  mesh.sourceFile = path;
  mesh.scheme = scheme;
  fillCage(path, scan, obj, mesh);
  const Topology topology = topologyOf(mesh);
  for (const MeshTag& tag : scan.tags) checkTag(path, tag, topology);
  mesh.tags = std::move(scan.tags);
  try {
    mesh.finalize();
  } catch (const Error& e) {
    throw Error("{}: {}", path, e.what());
  }
  return mesh;
}

// Writing ------------------------------------------------------------------------------------

namespace {

void checkTagWord(const Mesh& mesh, const std::string& word) {
  if (word.empty() || word.find_first_of(" \t\r\n#") != std::string::npos)
    throw Error("mesh '{}': tag word '{}' cannot be written to OBJ (empty or with blanks)", mesh.name, word);
}

std::string formatTag(const Mesh& mesh, const MeshTag& tag) {
  checkTagWord(mesh, tag.name);
  std::string line = fmt::format("t {} {}/{}/{}", tag.name, tag.ints.size(), tag.floats.size(), tag.strings.size());
  for (int i : tag.ints) line += fmt::format(" {}", i);
  for (float f : tag.floats) line += fmt::format(" {}", f);
  for (const std::string& s : tag.strings) {
    checkTagWord(mesh, s);
    line += " " + s;
  }
  return line + "\n";
}

}  // namespace

void writeObj(const Mesh& mesh, const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error("{}: cannot write the file ({})", path, std::strerror(errno));
  const std::vector<Vec3f>& cage = mesh.restPositions.empty() ? mesh.positions : mesh.restPositions;
  const bool hasUv = !mesh.faceUvIndices.empty();
  std::string text = fmt::format("# Razor mesh '{}' ({} cage), {} vertices, {} faces\n", mesh.name,
                                 schemeName(mesh.scheme), cage.size(), mesh.faceVertexCounts.size());
  // fmt's shortest form reads back to the same float.
  for (Vec3f p : cage) text += fmt::format("v {} {} {}\n", p.x, p.y, p.z);
  if (hasUv)
    for (Vec2f uv : mesh.uvs) text += fmt::format("vt {} {}\n", uv.x, uv.y);
  size_t offset = 0;
  for (int n : mesh.faceVertexCounts) {
    text += "f";
    for (int k = 0; k < n; ++k, ++offset) {
      text += fmt::format(" {}", mesh.faceVertexIndices.at(offset) + 1);
      if (hasUv) text += fmt::format("/{}", mesh.faceUvIndices.at(offset) + 1);
    }
    text += "\n";
  }
  for (const MeshTag& tag : mesh.tags) text += formatTag(mesh, tag);
  out << text;
  out.close();
  if (!out) throw Error("{}: cannot write the file ({})", path, std::strerror(errno));
}

}  // namespace razor
