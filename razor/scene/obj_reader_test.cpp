#include "razor/testing/temp_dir.h"
#include "razor/scene/obj_reader.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "razor/core/error.h"

namespace razor {
namespace {

namespace fs = std::filesystem;

using testing_support::TempDir;

// Reads `text` as an OBJ file and returns the error message (empty when it loaded).
std::string errorOf(const TempDir& dir, const std::string& text, std::string* file = nullptr) {
  const std::string path = dir.write("bad.obj", text);
  if (file) *file = path;
  try {
    readObj(path, SubdivisionScheme::CatmullClark, "bad");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

const char* kCube =
    "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n"
    "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\nf 2 3 7 6\n";

// Faces ---------------------------------------------------------------------------------------

// Issue 14: a face of 1e7 vertices ended in "internal error: std::bad_alloc". Faces over
// OpenSubdiv's limit are refused with their line; one at the limit still loads.
TEST(ObjReader, RefusesAFaceOverTheFaceSizeLimitNamingItsLine) {
  TempDir dir;
  auto ngon = [](int n) {
    std::string text = "# a fan\n";
    for (int k = 0; k < n; ++k)
      text += fmt::format("v {} {} 0\n", std::cos(2 * kPi * k / n), std::sin(2 * kPi * k / n));
    text += "f";
    for (int k = 1; k <= n; ++k) text += fmt::format(" {}", k);
    return text + "\n";
  };
  const int over = kMaxFaceVertices + 1;
  const std::string message = errorOf(dir, ngon(over));
  EXPECT_NE(message.find(fmt::format("bad.obj:{}:", over + 2)), std::string::npos) << message;
  EXPECT_NE(message.find(fmt::format("a face of {} vertices is over the limit of {}", over, kMaxFaceVertices)),
            std::string::npos) << message;
  const std::string path = dir.write("limit.obj", ngon(kMaxFaceVertices));
  const Mesh mesh = readObj(path, SubdivisionScheme::Bilinear, "limit");
  EXPECT_EQ(mesh.patches.size(), size_t(kMaxFaceVertices - 2));
}

TEST(Mesh, RefusesAFaceOverTheFaceSizeLimit) {
  Mesh mesh;
  mesh.name = "huge";
  const int n = kMaxFaceVertices + 1;
  for (int k = 0; k < n; ++k) mesh.restPositions.push_back({std::cos(2 * kPi * k / n), std::sin(2 * kPi * k / n), 0});
  mesh.faceVertexCounts = {n};
  for (int k = 0; k < n; ++k) mesh.faceVertexIndices.push_back(k);
  try {
    mesh.finalize();
    ADD_FAILURE() << "a face of " << n << " vertices loaded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(fmt::format("face 0 has {} vertices, over the limit of {}", n, kMaxFaceVertices)),
              std::string::npos) << e.what();
  }
}

TEST(ObjReader, KeepsQuadsTrianglesAndNgons) {
  TempDir dir;
  const std::string path = dir.write("mixed.obj",
                                     "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nv 3 0.5 0\nv 2.5 2 0\n"
                                     "f 1 2 3 4\n"
                                     "f 2 5 3\n"
                                     "f 5 7 6 8 3\n");
  const Mesh mesh = readObj(path, SubdivisionScheme::Bilinear, "mixed");
  EXPECT_EQ(mesh.name, "mixed");
  EXPECT_EQ(mesh.sourceFile, path);
  EXPECT_EQ(mesh.scheme, SubdivisionScheme::Bilinear);
  EXPECT_EQ(mesh.restPositions.size(), 8u);
  EXPECT_EQ(mesh.faceVertexCounts, (std::vector<int>{4, 3, 5}));
  EXPECT_EQ(mesh.faceVertexIndices, (std::vector<int>{0, 1, 2, 3, 1, 4, 2, 4, 6, 5, 7, 2}));
  // One quad patch, one degenerate quad for the triangle, three for the fanned pentagon.
  ASSERT_EQ(mesh.patches.size(), 5u);
  EXPECT_EQ(mesh.patches[1].v[2], mesh.patches[1].v[3]);
  EXPECT_EQ(mesh.patches[4].face, 2);
  EXPECT_TRUE(mesh.uvs.empty());
  EXPECT_TRUE(mesh.faceUvIndices.empty());
  EXPECT_EQ(mesh.restPositions[6], Vec3f(3, 0.5f, 0));
}

TEST(ObjReader, MergesGroupsAndObjectsInFileOrder) {
  TempDir dir;
  const std::string path = dir.write("groups.obj",
                                     "mtllib none.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                                     "o first\ng a\nusemtl red\nf 1 2 3\n"
                                     "g b\nusemtl blue\nf 1 3 4\ns 1\n"
                                     "o second\nf 4 3 2 1\n");
  const Mesh mesh = readObj(path, SubdivisionScheme::CatmullClark, "groups");
  EXPECT_EQ(mesh.faceVertexCounts, (std::vector<int>{3, 3, 4}));
  EXPECT_EQ(mesh.faceVertexIndices, (std::vector<int>{0, 1, 2, 0, 2, 3, 3, 2, 1, 0}));
}

TEST(ObjReader, ResolvesRelativeIndices) {
  TempDir dir;
  const std::string path = dir.write("relative.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf -3 -2 -1\n");
  EXPECT_EQ(readObj(path, SubdivisionScheme::Bilinear, "r").faceVertexIndices, (std::vector<int>{0, 1, 2}));
}

TEST(ObjReader, KeepsFacesOverTwoHundredFiftyFiveVertices) {
  // tinyobjloader stores face sizes in a byte; the reader takes them from its scan.
  TempDir dir;
  std::string text, face = "f";
  const int n = 300;
  for (int i = 0; i < n; ++i) {
    const float a = 2 * kPi * float(i) / n;
    text += fmt::format("v {} {} 0\n", std::cos(a), std::sin(a));
    face += fmt::format(" {}", i + 1);
  }
  const Mesh mesh = readObj(dir.write("disc.obj", text + face + "\n"), SubdivisionScheme::Bilinear, "disc");
  EXPECT_EQ(mesh.faceVertexCounts, (std::vector<int>{n}));
  EXPECT_EQ(mesh.patches.size(), size_t(n - 2));
}

TEST(ObjReader, TexcoordsOnlyWhenEveryFaceHasThem) {
  TempDir dir;
  const std::string all = dir.write("all.obj",
                                    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                                    "f 1/1 2/2 3/3\nf 1/1/1 3/3/1 4/4/1\nvn 0 0 1\n");
  const Mesh withUv = readObj(all, SubdivisionScheme::Bilinear, "all");
  ASSERT_EQ(withUv.uvs.size(), 4u);
  EXPECT_EQ(withUv.uvs[2], (Vec2f{1, 1}));
  EXPECT_EQ(withUv.faceUvIndices, (std::vector<int>{0, 1, 2, 0, 2, 3}));
  EXPECT_EQ(withUv.patches[1].uv[1], 2);

  const std::string some = dir.write("some.obj",
                                     "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\n"
                                     "f 1/1 2/2 3/3\nf 1//1 3//1 4//1\nvn 0 0 1\n");
  const Mesh withoutUv = readObj(some, SubdivisionScheme::Bilinear, "some");
  EXPECT_TRUE(withoutUv.uvs.empty());
  EXPECT_TRUE(withoutUv.faceUvIndices.empty());
  EXPECT_EQ(withoutUv.patches[0].uv[0], -1);
}

// Tags ----------------------------------------------------------------------------------------

TEST(ObjReader, KeepsOpenSubdivTags) {
  TempDir dir;
  const std::string path = dir.write("tags.obj", std::string(kCube) +
                                                     "t crease 2/1/0 0 1 2.5\n"           // line 15
                                                     "t crease 4/2/0 1 2 2 3 1 10\n"      // line 16
                                                     "t corner 1/1/0 6 4\n"               // line 17
                                                     "t hole 1/0/0 3\n"                   // line 18
                                                     "t interpolateboundary 1/0/0 1 \n"   // line 19
                                                     "t creasemethod 0/0/1 chaikin\n"     // line 20
                                                     "t smoothtriangles 0/0/1 smooth # a comment\n"
                                                     "t vertexedit 2/1/3 7 1 0.5 add P value\n");
  const Mesh mesh = readObj(path, SubdivisionScheme::CatmullClark, "tags");
  ASSERT_EQ(mesh.tags.size(), 8u);
  const MeshTag& crease = mesh.tags[0];
  EXPECT_EQ(crease.name, "crease");
  EXPECT_EQ(crease.ints, (std::vector<int>{0, 1}));
  EXPECT_EQ(crease.floats, (std::vector<float>{2.5f}));
  EXPECT_TRUE(crease.strings.empty());
  EXPECT_EQ(crease.line, 15);
  EXPECT_EQ(mesh.tags[1].ints, (std::vector<int>{1, 2, 2, 3}));
  EXPECT_EQ(mesh.tags[1].floats, (std::vector<float>{1, 10}));
  EXPECT_EQ(mesh.tags[2].name, "corner");
  EXPECT_EQ(mesh.tags[2].ints, (std::vector<int>{6}));
  EXPECT_EQ(mesh.tags[2].floats, (std::vector<float>{4}));
  EXPECT_EQ(mesh.tags[3].name, "hole");
  EXPECT_EQ(mesh.tags[3].ints, (std::vector<int>{3}));
  EXPECT_EQ(mesh.tags[4].name, "interpolateboundary");
  EXPECT_EQ(mesh.tags[4].ints, (std::vector<int>{1}));
  EXPECT_EQ(mesh.tags[4].line, 19);
  EXPECT_EQ(mesh.tags[5].strings, (std::vector<std::string>{"chaikin"}));
  EXPECT_EQ(mesh.tags[6].strings, (std::vector<std::string>{"smooth"}));
  EXPECT_EQ(mesh.tags[7].strings, (std::vector<std::string>{"add", "P", "value"}));
}

TEST(ObjReader, KeepsTagsAfterTheLastObject) {
  // tinyobjloader drops these (they follow the last object with faces); the scan keeps them.
  TempDir dir;
  const std::string path = dir.write("late.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\no a\nf 1 2 3 4\n"
                                                 "o b\nt crease 2/1/0 0 1 3\nt hole 1/0/0 0\n");
  const Mesh mesh = readObj(path, SubdivisionScheme::CatmullClark, "late");
  ASSERT_EQ(mesh.tags.size(), 2u);
  EXPECT_EQ(mesh.tags[0].name, "crease");
  EXPECT_EQ(mesh.tags[1].name, "hole");
  EXPECT_EQ(mesh.tags[1].line, 9);
}

// Writing -------------------------------------------------------------------------------------

TEST(ObjReader, WriteThenReadGivesTheSameMesh) {
  TempDir dir;
  const std::string source = dir.write("source.obj",
                                       "v 0.1 -2.5e-3 3\nv 1 0 0\nv 1 1 0.333333343\nv 0 1 0\nv 2 0.5 0\n"
                                       "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\n"
                                       "f 1/1 2/2 3/3 4/4\nf 2/2 5/5 3/3\n"
                                       "t crease 2/1/0 1 2 0.1\nt corner 1/1/0 4 1e-3\nt creasemethod 0/0/1 chaikin\n");
  const Mesh original = readObj(source, SubdivisionScheme::CatmullClark, "m");
  const std::string copy = dir.path("copy.obj");
  writeObj(original, copy);
  const Mesh again = readObj(copy, SubdivisionScheme::CatmullClark, "m");
  EXPECT_EQ(again.restPositions, original.restPositions);
  EXPECT_EQ(again.uvs, original.uvs);
  EXPECT_EQ(again.faceVertexCounts, original.faceVertexCounts);
  EXPECT_EQ(again.faceVertexIndices, original.faceVertexIndices);
  EXPECT_EQ(again.faceUvIndices, original.faceUvIndices);
  ASSERT_EQ(again.tags.size(), original.tags.size());
  for (size_t i = 0; i < again.tags.size(); ++i) {
    EXPECT_EQ(again.tags[i].name, original.tags[i].name);
    EXPECT_EQ(again.tags[i].ints, original.tags[i].ints);
    EXPECT_EQ(again.tags[i].floats, original.tags[i].floats);
    EXPECT_EQ(again.tags[i].strings, original.tags[i].strings);
  }
}

TEST(ObjReader, WriteRefusesTagWordsWithBlanks) {
  TempDir dir;
  Mesh mesh = readObj(dir.write("cube.obj", kCube), SubdivisionScheme::CatmullClark, "cube");
  mesh.tags.push_back({"two words", {}, {}, {}, 0});
  EXPECT_THROW(writeObj(mesh, dir.path("out.obj")), Error);
}

// Errors: each names the file and, where one is to blame, the line -------------------------------

TEST(ObjReaderErrors, MissingFileAndDirectory) {
  TempDir dir;
  const std::string missing = dir.path("missing.obj");
  try {
    readObj(missing, SubdivisionScheme::Bilinear, "m");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(missing, 0), 0u) << e.what();
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos) << e.what();
  }
  try {
    readObj(dir.path(""), SubdivisionScheme::Bilinear, "m");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("directory"), std::string::npos) << e.what();
  }
}

TEST(ObjReaderErrors, EmptyMesh) {
  TempDir dir;
  std::string file;
  const std::string message = errorOf(dir, "", &file);
  EXPECT_EQ(message.rfind(file + ": the file has no faces", 0), 0u) << message;
  EXPECT_NE(errorOf(dir, "# only a comment\nv 0 0 0\nv 1 0 0\n").find("no faces"), std::string::npos);
}

TEST(ObjReaderErrors, OutOfRangeIndex) {
  TempDir dir;
  std::string file;
  const std::string message = errorOf(dir, "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\nf 1 2 40\nv 0 1 0\n", &file);
  EXPECT_EQ(message, file + ":5: face index 40 is out of range (the file has 4 vertices)");
  EXPECT_NE(errorOf(dir, "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 -4\n").find(":4: relative face index -4"), std::string::npos);
  EXPECT_NE(errorOf(dir, "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 99999999999\n").find(":4: face index 99999999999 is out of range"),
            std::string::npos);
  EXPECT_NE(errorOf(dir, "v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nf 1/1 2/1 3/2\n").find(":5: texture coordinate index 2 is out of range"),
            std::string::npos);
  EXPECT_NE(errorOf(dir, "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1//1 2//1 3//1\n").find(":4: normal index 1 is out of range"),
            std::string::npos);
}

TEST(ObjReaderErrors, ZeroIndex) {
  TempDir dir;
  std::string file;
  const std::string message = errorOf(dir, "v 0 0 0\nv 1 0 0\nv 1 1 0\n\nf 0 1 2\n", &file);
  EXPECT_EQ(message, file + ":5: face index 0 is invalid (OBJ indices start at 1)");
}

TEST(ObjReaderErrors, MalformedFaces) {
  TempDir dir;
  const std::string header = "v 0 0 0\nv 1 0 0\nv 1 1 0\n";
  EXPECT_NE(errorOf(dir, header + "f 1 2\n").find(":4: a face needs at least 3 vertices, this one has 2"), std::string::npos);
  EXPECT_NE(errorOf(dir, header + "f 1 2 x\n").find(":4: face index 'x' is not an integer"), std::string::npos);
  EXPECT_NE(errorOf(dir, header + "f 1/ 2/ 3/\n").find(":4: face corner '1/' is malformed"), std::string::npos);
  EXPECT_NE(errorOf(dir, header + "f 1/1/1/1 2 3\n").find(":4: face corner '1/1/1/1' has more"), std::string::npos);
}

TEST(ObjReaderErrors, NonFiniteCoordinates) {
  TempDir dir;
  std::string file;
  const std::string message = errorOf(dir, "v 0 0 0\nv 1 nan 0\nv 1 1 0\nf 1 2 3\n", &file);
  EXPECT_EQ(message, file + ":2: vertex coordinate 'nan' is not a finite number");
  EXPECT_NE(errorOf(dir, "v 0 0 0\nv 1 0 inf\nv 1 1 0\nf 1 2 3\n").find(":2: vertex coordinate 'inf'"), std::string::npos);
  // Finite in double, not in float.
  EXPECT_NE(errorOf(dir, "v 0 0 0\nv 1 0 1e39\nv 1 1 0\nf 1 2 3\n").find(":2: vertex coordinate '1e39'"), std::string::npos);
  // tinyobjloader would read these as 0 without a word.
  EXPECT_NE(errorOf(dir, "v 0 0 0\nv 1 abc 0\nv 1 1 0\nf 1 2 3\n").find(":2: vertex coordinate 'abc'"), std::string::npos);
  EXPECT_NE(errorOf(dir, "v 0 0 0\nv 1 0\nv 1 1 0\nf 1 2 3\n").find(":2: `v` needs 3 coordinates, this line has 2"),
            std::string::npos);
  EXPECT_NE(errorOf(dir, "v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 NaN\nf 1 2 3\n").find(":4: texture coordinate 'NaN'"),
            std::string::npos);
  // Skin weights (tinyobjloader converts their indices to int unchecked: the fuzzer's
  // fuzz/crashes/obj_reader-crash-1e7ac4cb... reproducer, now a seed).
  EXPECT_NE(errorOf(dir, "v 0 0 0\nv 1 0 0\nv 1 1 0\nvw 1 1e39 0.5\nf 1 2 3\n").find(":4: `vw` value '1e39'"),
            std::string::npos);
  EXPECT_NE(errorOf(dir, "v 0 0 0\nv 1 0 0\nv 1 1 0\nvw 1 3e9 0.5\nf 1 2 3\n").find(":4: `vw` index '3e9' is out of range"),
            std::string::npos);
  // tinyobjloader reads a `vw` line's comment as numbers too (obj_reader-crash-b7c226e9...).
  EXPECT_NE(errorOf(dir, "v 0 0 0\nv 1 0 0\nv 1 1 0\nvw #no 1e39-x.\nf 1 2 3\n").find(":4: `vw` value '#no'"),
            std::string::npos);
}

TEST(ObjReaderErrors, MalformedTags) {
  TempDir dir;
  const std::string cube = kCube;  // 14 lines
  EXPECT_NE(errorOf(dir, cube + "t crease 2/1/0 0 1\n").find(":15: tag 'crease' declares 2/1/0 (3 values) but the line has 2"),
            std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t corner 1/1/0 0 1 2\n").find(":15: tag 'corner' declares 1/1/0 (2 values) but the line has 3"),
            std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t crease 2/1 0 1 3\n").find(":15: tag 'crease': counts '2/1' must read NINTS/NFLOATS/NSTRINGS"),
            std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t crease 2/1/0 0 x 3\n").find(":15: tag 'crease': 'x' is not an integer"), std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t crease 2/1/0 0 1 nan\n").find(":15: tag 'crease': 'nan' is not a finite number"),
            std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t\n").find(":15: a `t` tag needs a name"), std::string::npos);
  // Semantic checks, as OpenSubdiv reads the tags.
  EXPECT_NE(errorOf(dir, cube + "t crease 2/1/0 0 8 1\n").find(":15: tag 'crease': vertex 8 is out of range"), std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t crease 2/1/0 0 6 1\n").find(":15: tag 'crease': vertices 0 and 6 share no edge"),
            std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t crease 3/1/0 0 1 2 1\n").find(":15: tag 'crease' needs pairs"), std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t corner 1/0/0 0\n").find(":15: tag 'corner' needs one sharpness"), std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t hole 1/0/0 6\n").find(":15: tag 'hole': face 6 is out of range"), std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t interpolateboundary 1/0/0 7\n").find(":15: tag 'interpolateboundary' needs one int"),
            std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t creasemethod 0/0/1 sharp\n").find(":15: tag 'creasemethod' needs one string"),
            std::string::npos);
}

TEST(ObjReaderErrors, HugeCountsCostNothing) {
  TempDir dir;
  const std::string cube = kCube;
  EXPECT_NE(errorOf(dir, cube + "t crease 1000000/0/0 1 2\n").find(":15: tag 'crease' declares 1000000/0/0"), std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t crease 99999999999/0/0 1 2\n").find(":15: tag 'crease': counts '99999999999/0/0' must be"),
            std::string::npos);
  EXPECT_NE(errorOf(dir, cube + "t crease -2/1/0 1 2 3\n").find(":15: tag 'crease': counts"), std::string::npos);
}

TEST(ObjReaderErrors, BinaryData) {
  TempDir dir;
  std::string text = kCube;
  text[5] = '\0';
  EXPECT_NE(errorOf(dir, text).find("contains NUL bytes"), std::string::npos);
}

TEST(ObjReaderErrors, GarbageNeverCrashes) {
  // Every prefix of a tagged cube and a few byte flips: an Error or a mesh, never a crash.
  TempDir dir;
  const std::string text = std::string(kCube) + "vt 0 0\nt crease 2/1/0 0 1 2\nt hole 1/0/0 1\n";
  int errors = 0;
  for (size_t n = 0; n <= text.size(); ++n)
    if (!errorOf(dir, text.substr(0, n)).empty()) ++errors;
  for (size_t i = 0; i < text.size(); i += 3) {
    for (char c : {'/', '-', 'e', '9', ' ', '\n', '\r', 'f'}) {
      std::string flipped = text;
      flipped[i] = c;
      if (!errorOf(dir, flipped).empty()) ++errors;
    }
  }
  EXPECT_GT(errors, 0);
}

// The corpus ----------------------------------------------------------------------------------

TEST(ObjReader, LoadsTheWholeCorpus) {
  const fs::path corpus = fs::path(RAZOR_SOURCE_DIR "/../shared/corpus");
  if (!fs::is_directory(corpus)) GTEST_SKIP() << "no corpus at " << corpus << " (it is optional for users)";
  int files = 0;
  size_t faces = 0, tags = 0;
  for (const char* folder : {"opensubdiv", "meshes"}) {
    if (!fs::is_directory(corpus / folder)) continue;
    for (const auto& entry : fs::directory_iterator(corpus / folder)) {
      if (entry.path().extension() != ".obj") continue;
      SCOPED_TRACE(entry.path().string());
      try {
        const Mesh mesh = readObj(entry.path().string(), SubdivisionScheme::CatmullClark, entry.path().stem().string());
        EXPECT_FALSE(mesh.patches.empty());
        ++files;
        faces += mesh.faceVertexCounts.size();
        tags += mesh.tags.size();
      } catch (const Error& e) {
        ADD_FAILURE() << e.what();
      }
    }
  }
  std::cout << fmt::format("corpus: {} OBJ files, {} faces, {} tags\n", files, faces, tags);
  RecordProperty("corpus_files", files);
  EXPECT_GT(files, 90);
}

}  // namespace
}  // namespace razor
