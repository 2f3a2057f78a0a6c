#include "pyroclast/points.h"

#include "pyroclast/animation.h"
#include "pyroclast/error.h"
#include "pyroclast/memory.h"
#include "pyroclast/openvdb_init.h"
#include "pyroclast/puff.h"
#include "pyroclast/scene_keys.h"

#include <openvdb/openvdb.h>
#include <openvdb/points/PointCount.h>
#include <openvdb/points/PointDataGrid.h>

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <new>

namespace pyroclast {

namespace {

constexpr double kAbsent = std::numeric_limits<double>::quiet_NaN(); // a value the point does not carry

// The values a point may carry, in the order of the CSV columns that hold them.
enum Field { kX, kY, kZ, kRadius, kR, kG, kB, kDensity, kThickness, kAmplitude, kFrequency, kOctaves, kSoftness,
             kSeed, kTemperature, kAnisotropy, kFieldCount };

// The fields that scene format 5 adds: read from format 5 on, ignored (and named so) before.
constexpr bool looks_field(int f) { return f == kTemperature || f == kAnisotropy; }

struct FieldInfo {
    const char *name;
    KeyRange range; // the [[puff]] key's the field stands for
    bool integer;
};

// The field of each CSV column, in the order of Field, takes the range of the [[puff]] key it
// stands for, from the scene-key table.
const std::array<FieldInfo, kFieldCount> &fields() {
    static const std::array<FieldInfo, kFieldCount> out = [] {
        constexpr std::array<std::pair<const char *, const char *>, kFieldCount> columns = {{
            {"x", "center"},          {"y", "center"},         {"z", "center"},         {"radius", "radius"},
            {"r", "color"},           {"g", "color"},          {"b", "color"},          {"density", "density"},
            {"thickness", "thickness"}, {"amplitude", "amplitude"}, {"frequency", "frequency"},
            {"octaves", "octaves"},   {"softness", "softness"}, {"seed", "seed"},     {"temperature", "temperature"},
            {"anisotropy", "anisotropy"},
        }};
        std::array<FieldInfo, kFieldCount> f;
        for (size_t i = 0; i < kFieldCount; ++i) {
            const SceneKey &key = *find_key(Section::Puff, columns[i].second);
            f[i] = {columns[i].first, key.range, key.kind == KeyKind::Integer};
        }
        return f;
    }();
    return out;
}

std::string range_text(const FieldInfo &f) {
    const KeyRange &r = f.range;
    char buf[96];
    if (std::isfinite(r.lo) && std::isfinite(r.hi) && f.integer)
        std::snprintf(buf, sizeof buf, "an integer in [%.0f, %.0f]", r.lo, r.hi);
    else if (std::isfinite(r.lo) && std::isfinite(r.hi))
        std::snprintf(buf, sizeof buf, "in %s%g, %g%s", r.lo_open ? "(" : "[", r.lo, r.hi, r.hi_open ? ")" : "]");
    else if (std::isfinite(r.lo))
        std::snprintf(buf, sizeof buf, "%s %g", r.lo_open ? ">" : ">=", r.lo);
    else
        std::snprintf(buf, sizeof buf, "a finite number");
    return buf;
}

// Empty when v is a valid value of field f, else what is wrong with it.
std::string invalid(const FieldInfo &f, double v) {
    if (!std::isfinite(v))
        return "expected a finite number";
    if (f.integer && v != std::floor(v))
        return std::string("expected an integer (") + f.name + " is " + range_text(f) + ")";
    if (!f.range.contains(v))
        return std::string(f.name) + " must be " + range_text(f);
    return {};
}

// A points file's point count, checked against the memory it would take before any is read.
void check_point_memory(const std::string &path, double points) {
    const MemoryLimit limit = memory_limit(0);
    const double need = points * double(bytes_per_puff()), have = 0.5 * limit.bytes;
    if (need > have)
        throw SceneError(path, 0, 0,
                         "about " + std::to_string(int64_t(points)) + " points would need " + bytes_text(need) +
                             " of memory to render, more than half of what " + limit.reason + " leaves (" +
                             bytes_text(limit.bytes) + "): split the file or thin the points");
}

// The puff of a point: the entry's values, with those the point carries (v[f], NaN where it
// carries none), placed by the entry's translate and scale; `index` counts points from 1.
Puff make_puff(const Points &e, const double *v, uint64_t index) {
    Puff p = e.puff;
    p.center = e.scale * V3d(v[kX], v[kY], v[kZ]) + e.translate;
    p.radius = e.scale * (std::isnan(v[kRadius]) ? e.puff.radius : v[kRadius]);
    if (!std::isnan(v[kR]))
        p.color = Rgb(v[kR], v[kG], v[kB]);
    auto take = [&](Field f, double &key) {
        if (!std::isnan(v[f]))
            key = v[f];
    };
    take(kDensity, p.density);
    take(kThickness, p.thickness);
    take(kAmplitude, p.amplitude);
    take(kFrequency, p.frequency);
    take(kSoftness, p.softness);
    if (!std::isnan(v[kOctaves]))
        p.octaves = int(v[kOctaves]);
    // A point's temperature is its T_core: the entry's T_edge, or its own where the entry has
    // no temperature (then it burns evenly).
    if (!std::isnan(v[kTemperature])) {
        if (!p.blackbody)
            p.temperature_edge = v[kTemperature];
        p.blackbody = true;
        p.temperature_core = v[kTemperature];
    }
    take(kAnisotropy, p.anisotropy);
    // Seeds wrap modulo 2³², as the offset added to an index may pass it.
    p.seed = std::isnan(v[kSeed]) ? uint32_t((index + e.seed_offset) & 0xffffffffu) : uint32_t(v[kSeed]);
    return p;
}

std::string_view trim(std::string_view s) {
    const size_t b = s.find_first_not_of(" \t");
    if (b == std::string_view::npos)
        return {};
    return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

// Whether a CSV line is skipped: blank, or a '#' comment.
bool skipped(std::string_view line) {
    const std::string_view t = trim(line);
    return t.empty() || t.front() == '#';
}

// A CSV line's fields, trimmed, with the 1-based column where each starts.
struct Cell {
    std::string_view text;
    uint32_t column;
};

void split(std::string_view line, std::vector<Cell> &cells) {
    cells.clear();
    for (size_t start = 0;;) {
        const size_t comma = line.find(',', start);
        const std::string_view raw = line.substr(start, comma == std::string_view::npos ? line.npos : comma - start);
        const size_t lead = raw.find_first_not_of(" \t");
        cells.push_back({trim(raw), uint32_t(start + (lead == raw.npos ? raw.size() : lead) + 1)});
        if (comma == std::string_view::npos)
            break;
        start = comma + 1;
    }
}

bool read_line(std::istream &in, std::string &line) {
    if (!std::getline(in, line))
        return false;
    if (!line.empty() && line.back() == '\r')
        line.pop_back();
    return true;
}

void read_csv(const Points &e, const std::string &path, PointsFile &out) {
    std::ifstream in(path, std::ios::binary);
    if (!in)
        throw SceneError(path, 0, 0, "cannot read points file: permission denied or unreadable");
    {
        // Rows, at most: a count of lines, before anything is allocated.
        uint64_t lines = 0;
        char buf[1 << 16];
        while (in.read(buf, sizeof buf) || in.gcount() > 0)
            lines += uint64_t(std::count(buf, buf + in.gcount(), '\n'));
        check_point_memory(path, double(lines));
        in.clear();
        in.seekg(0);
    }
    std::string line;
    uint32_t line_no = 0;
    while (read_line(in, line) && (++line_no, skipped(line))) {
    }
    if (in.eof() && skipped(line))
        throw SceneError(path, 0, 0, "empty points file: expected a header row naming the columns x, y, z");

    // The header: which field each column holds (-1: ignored).
    std::vector<Cell> cells;
    split(line, cells);
    std::vector<int> field_of(cells.size(), -1);
    std::array<int, kFieldCount> column_of;
    column_of.fill(-1);
    for (size_t c = 0; c < cells.size(); ++c) {
        const std::string name(cells[c].text);
        if (name.empty())
            throw SceneError(path, line_no, cells[c].column, "empty column name in the header row");
        for (size_t d = 0; d < c; ++d)
            if (cells[d].text == cells[c].text)
                throw SceneError(path, line_no, cells[c].column, "column '" + name + "' appears twice in the header");
        for (int f = 0; f < kFieldCount; ++f)
            if (name == fields()[size_t(f)].name && (e.format >= kLooksFormat || !looks_field(f))) {
                field_of[c] = f;
                column_of[size_t(f)] = int(c);
            }
        if (field_of[c] < 0)
            out.ignored.push_back(name);
    }
    for (int f : {kX, kY, kZ})
        if (column_of[size_t(f)] < 0)
            throw SceneError(path, line_no, 1,
                             std::string("the header has no column '") + fields()[size_t(f)].name +
                                 "': a points file needs x, y and z (and may have radius, r, g, b, density, "
                                 "thickness, amplitude, frequency, octaves, softness, seed, and from format 5 "
                                 "temperature, anisotropy)");
    const int colours = int(column_of[kR] >= 0) + int(column_of[kG] >= 0) + int(column_of[kB] >= 0);
    if (colours != 0 && colours != 3)
        throw SceneError(path, line_no, 1, "the colour needs all three columns r, g, b, or none of them");

    const size_t n_columns = cells.size();
    uint64_t index = 0;
    while (read_line(in, line)) {
        ++line_no;
        if (skipped(line))
            continue;
        split(line, cells);
        if (cells.size() != n_columns)
            throw SceneError(path, line_no,
                             cells.size() > n_columns ? cells[n_columns].column : uint32_t(line.size() + 1),
                             "expected " + std::to_string(n_columns) + " fields as in the header, got " +
                                 std::to_string(cells.size()));
        double v[kFieldCount];
        std::fill(v, v + kFieldCount, kAbsent);
        for (size_t c = 0; c < n_columns; ++c) {
            const int f = field_of[c];
            if (f < 0)
                continue;
            const FieldInfo &info = fields()[size_t(f)];
            const std::string_view text = cells[c].text;
            if (text.empty()) {
                if (f == kX || f == kY || f == kZ)
                    throw SceneError(path, line_no, cells[c].column,
                                     std::string("column ") + info.name + ": a point needs its position");
                continue;
            }
            double x = 0;
            const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), x);
            if (ec != std::errc() || ptr != text.data() + text.size())
                throw SceneError(path, line_no, cells[c].column,
                                 std::string("column ") + info.name + ": expected a number, got '" + std::string(text) +
                                     "'");
            if (const std::string why = invalid(info, x); !why.empty())
                throw SceneError(path, line_no, cells[c].column,
                                 std::string("column ") + info.name + ": " + why + ", got " + std::string(text));
            v[f] = x;
        }
        if (colours == 3 && (std::isnan(v[kR]) != std::isnan(v[kG]) || std::isnan(v[kR]) != std::isnan(v[kB])))
            throw SceneError(path, line_no, cells[size_t(column_of[kR])].column,
                             "the colour needs all three of r, g, b, or none of them");
        out.puffs.push_back(make_puff(e, v, ++index));
    }
}

std::string grid_list(openvdb::io::File &file) {
    std::string names;
    for (auto it = file.beginName(); it != file.endName(); ++it)
        names += (names.empty() ? "" : ", ") + it.gridName();
    return names.empty() ? "no grids" : "grids " + names;
}

// Attribute `name` of a points leaf as values of type T, or nullptr when the leaf has none. A
// file whose attribute holds another type, or fewer values than the leaf has points (a damaged
// file: reading on would run past the array), is an error naming the attribute.
template <class T>
std::unique_ptr<openvdb::points::AttributeHandle<T>> attribute(const openvdb::points::PointDataTree::LeafNodeType &leaf,
                                                               const char *name, const char *expected,
                                                               const std::string &path) {
    const size_t i = leaf.attributeSet().descriptor().find(name);
    if (i == openvdb::points::AttributeSet::INVALID_POS)
        return nullptr;
    const openvdb::points::AttributeArray &a = leaf.constAttributeArray(i);
    if (!a.hasValueType<T>())
        throw SceneError(path, 0, 0,
                         std::string("attribute '") + name + "': expected " + expected + ", got " + a.type().first);
    if (!a.isUniform() && a.size() < leaf.getLastValue())
        throw SceneError(path, 0, 0,
                         std::string("attribute '") + name + "': " + std::to_string(a.size()) + " values for " +
                             std::to_string(leaf.getLastValue()) + " points in a leaf (a damaged file)");
    return std::make_unique<openvdb::points::AttributeHandle<T>>(a);
}

void read_vdb_file(const Points &e, const std::string &path, PointsFile &out) {
    initialize_openvdb();
    using namespace openvdb::points;
    openvdb::GridPtrVecPtr grids;
    std::string names;
    {
        openvdb::io::File file(path);
        file.open(false); // read every array now: each point is read, and a damaged one fails here
        names = grid_list(file);
        grids = file.getGrids();
        file.close();
    }
    std::vector<PointDataGrid::Ptr> point_grids;
    double count = 0;
    for (const openvdb::GridBase::Ptr &g : *grids)
        if (auto p = openvdb::gridPtrCast<PointDataGrid>(g)) {
            point_grids.push_back(p);
            count += double(pointCount(p->tree()));
        }
    if (point_grids.empty())
        throw SceneError(path, 0, 0, "no PointDataGrid in this OpenVDB file (it has " + names + ")");
    check_point_memory(path, count);

    std::vector<std::string> read = {"P", "pscale", "Cd", "density", "id"};
    if (e.format >= kLooksFormat)
        read.push_back("temperature");
    uint64_t index = 0;
    for (const PointDataGrid::Ptr &grid : point_grids) {
        const openvdb::math::Transform &xform = grid->transform();
        // A grid's leaves share one descriptor of its attributes.
        if (auto first = grid->tree().cbeginLeaf())
            for (const auto &[name, pos] : first->attributeSet().descriptor().map())
                if (std::find(read.begin(), read.end(), name) == read.end() &&
                    std::find(out.ignored.begin(), out.ignored.end(), name) == out.ignored.end())
                    out.ignored.push_back(name);
        for (auto leaf = grid->tree().cbeginLeaf(); leaf; ++leaf) {
            // Voxel n holds the points [offset n−1, offset n): offsets that fall back are a
            // damaged file (and would read past the arrays).
            for (openvdb::Index n = 1; n < PointDataTree::LeafNodeType::SIZE; ++n)
                if (leaf->getValue(n) < leaf->getValue(n - 1))
                    throw SceneError(path, 0, 0, "a PointDataGrid leaf whose point offsets decrease (a damaged file)");
            const auto P = attribute<openvdb::Vec3f>(*leaf, "P", "vec3s positions", path);
            if (!P)
                throw SceneError(path, 0, 0, "a PointDataGrid without positions (attribute 'P')");
            const auto radius = attribute<float>(*leaf, "pscale", "floats", path);
            const auto density = attribute<float>(*leaf, "density", "floats", path);
            const auto color = attribute<openvdb::Vec3f>(*leaf, "Cd", "vec3s colours", path);
            const auto temperature =
                e.format >= kLooksFormat ? attribute<float>(*leaf, "temperature", "floats", path) : nullptr;
            std::unique_ptr<AttributeHandle<int32_t>> id32;
            std::unique_ptr<AttributeHandle<int64_t>> id64;
            if (const size_t id_i = leaf->attributeSet().descriptor().find("id"); id_i != AttributeSet::INVALID_POS) {
                if (leaf->constAttributeArray(id_i).hasValueType<int64_t>())
                    id64 = attribute<int64_t>(*leaf, "id", "integers", path);
                else
                    id32 = attribute<int32_t>(*leaf, "id", "integers", path);
            }
            for (auto it = leaf->beginIndexOn(); it; ++it) {
                ++index;
                auto fail = [&](const std::string &what) {
                    throw SceneError(path, 0, 0, "point " + std::to_string(index) + ": " + what);
                };
                const openvdb::Vec3d ws = xform.indexToWorld(P->get(*it) + it.getCoord().asVec3d());
                double v[kFieldCount];
                std::fill(v, v + kFieldCount, kAbsent);
                v[kX] = ws.x();
                v[kY] = ws.y();
                v[kZ] = ws.z();
                if (!std::isfinite(v[kX]) || !std::isfinite(v[kY]) || !std::isfinite(v[kZ]))
                    fail("attribute P: expected a finite position");
                auto set = [&](Field f, double x, const char *attribute) {
                    if (const std::string why = invalid(fields()[f], x); !why.empty())
                        fail(std::string("attribute ") + attribute + ": " + why + ", got " + std::to_string(x));
                    v[f] = x;
                };
                if (radius)
                    set(kRadius, radius->get(*it), "pscale");
                if (density)
                    set(kDensity, density->get(*it), "density");
                if (color) {
                    const openvdb::Vec3f c = color->get(*it);
                    set(kR, c.x(), "Cd");
                    set(kG, c.y(), "Cd");
                    set(kB, c.z(), "Cd");
                }
                if (temperature)
                    set(kTemperature, temperature->get(*it), "temperature");
                if (id64)
                    set(kSeed, double(id64->get(*it)), "id");
                if (id32)
                    set(kSeed, double(id32->get(*it)), "id");
                out.puffs.push_back(make_puff(e, v, index));
            }
        }
    }
}

// A damaged file can fail anywhere inside OpenVDB (opening it, reading its arrays, counting its
// points): each is an error about the file.
void read_vdb(const Points &e, const std::string &path, PointsFile &out) {
    try {
        read_vdb_file(e, path, out);
    } catch (const openvdb::Exception &ex) {
        throw SceneError(path, 0, 0, std::string("cannot read points file as OpenVDB: ") + ex.what());
    } catch (const std::bad_alloc &) {
        // Before the points are counted: a length in the file that no memory holds.
        throw SceneError(path, 0, 0, "cannot read points file as OpenVDB: it asks for more memory than there is (a "
                                     "damaged file?)");
    }
}

} // namespace

void append_points(const Points &entry, const PointArrays &a, const std::string &source, std::vector<Puff> &puffs) {
    check_point_memory(source, double(a.count));
    puffs.reserve(puffs.size() + a.count);
    for (size_t i = 0; i < a.count; ++i) {
        double v[kFieldCount];
        std::fill(v, v + kFieldCount, kAbsent);
        auto set = [&](Field f, double x, const char *array) {
            if (const std::string why = invalid(fields()[f], x); !why.empty())
                throw SceneError(source, 0, 0, std::string(array) + "[" + std::to_string(i) + "]: " + why + ", got " +
                                                   std::to_string(x));
            v[f] = x;
        };
        for (int c = 0; c < 3; ++c)
            set(Field(kX + c), a.xyz[3 * i + size_t(c)], "positions");
        if (a.radius)
            set(kRadius, a.radius[i], "radius");
        if (a.rgb)
            for (int c = 0; c < 3; ++c)
                set(Field(kR + c), a.rgb[3 * i + size_t(c)], "color");
        if (a.density)
            set(kDensity, a.density[i], "density");
        if (a.seed)
            set(kSeed, double(a.seed[i]), "seed");
        if (a.temperature)
            set(kTemperature, a.temperature[i], "temperature");
        if (a.anisotropy)
            set(kAnisotropy, a.anisotropy[i], "anisotropy");
        puffs.push_back(make_puff(entry, v, i + 1));
    }
}

size_t bytes_per_puff() {
    // The scene's Puff, its PuffDensity on the heap (with the allocator's 16-byte header) and
    // the medium's pointer, bounding sphere and safe radius of it.
    return sizeof(Puff) + sizeof(PuffDensity) + 16 + sizeof(std::unique_ptr<DensitySource>) + sizeof(Sphere) +
           sizeof(double);
}

PointsFile read_points(const Points &entry, double frame) {
    PointsFile out;
    out.path = frame_path(entry.path, int(std::lround(frame)));
    std::error_code ec;
    auto where = [&]() -> std::string {
        return entry.source.empty() ? "" : " (" + entry.source + ":" + std::to_string(entry.line) + ")";
    };
    if (!std::filesystem::exists(out.path, ec))
        throw SceneError(out.path, 0, 0, "cannot read points file: no such file" + where());
    if (std::filesystem::is_directory(out.path, ec))
        throw SceneError(out.path, 0, 0, "cannot read points file: it is a directory" + where());
    const std::string ext = std::filesystem::path(out.path).extension().string();
    if (ext == ".csv")
        read_csv(entry, out.path, out);
    else if (ext == ".vdb")
        read_vdb(entry, out.path, out);
    else
        throw SceneError(out.path, 0, 0, "a points file is .csv or .vdb, got '" + ext + "'" + where());
    out.count = out.puffs.size();
    for (size_t i = 0; i < out.puffs.size(); ++i) {
        const V3d &c = out.puffs[i].center;
        if (i == 0)
            out.ws_min = out.ws_max = c;
        for (int a = 0; a < 3; ++a) {
            out.ws_min[a] = std::min(out.ws_min[a], c[a]);
            out.ws_max[a] = std::max(out.ws_max[a], c[a]);
        }
    }
    return out;
}

Scene with_points(const Scene &scene, double frame, std::vector<PointsFile> *files) {
    if (scene.points.empty())
        return scene;
    Scene s = scene;
    s.points.clear();
    for (const Points &entry : scene.points) {
        PointsFile f = read_points(entry, frame);
        // Multiple scattering's albedo c/κ must not pass 1 (it would create light), as the
        // reader checks the scene's own colours.
        if (scene.march.scattering == Scattering::Multiple)
            for (size_t i = 0; i < f.puffs.size(); ++i)
                if (const std::string excess = albedo_excess(f.puffs[i].color, scene.march.kappa); !excess.empty())
                    throw SceneError(f.path, 0, 0, "point " + std::to_string(i + 1) + ": its colour " + excess);
        s.puffs.insert(s.puffs.end(), f.puffs.begin(), f.puffs.end());
        if (files) {
            f.puffs = {};
            files->push_back(std::move(f));
        }
    }
    return s;
}

} // namespace pyroclast
