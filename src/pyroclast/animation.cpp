#include "pyroclast/animation.h"

#include "pyroclast/error.h"
#include "pyroclast/points.h"
#include "pyroclast/scene_keys.h"
#include "pyroclast/smoothstep.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <unordered_set>

namespace pyroclast {

V3d track_value(const Track &track, double frame) {
    const std::vector<double> &f = track.frames;
    if (frame <= f.front())
        return track.values.front();
    if (frame >= f.back())
        return track.values.back();
    const size_t i = size_t(std::upper_bound(f.begin(), f.end(), frame) - f.begin()) - 1;
    double u = (frame - f[i]) / (f[i + 1] - f[i]);
    if (track.ease == Ease::Smooth)
        u = smoothstep(0, 1, u);
    return track.values[i] + (track.values[i + 1] - track.values[i]) * u;
}

namespace {

// Sets the keyframed key of `entry` to a track's value (a number as its x).
template <class Entry> void set_key(Entry &entry, Section section, const Track &track, const V3d &v) {
    const SceneKey *key = find_key(section, track.key);
    if (!key || !key->keyable)
        return;
    if (track.vector)
        key->set(entry, v);
    else
        key->set(entry, v.x);
}

} // namespace

Scene scene_at_frame(const Scene &scene, double frame) {
    Scene s = with_points(scene, frame);
    for (const Track &t : scene.tracks) {
        const V3d v = track_value(t, frame);
        if (t.entity == Track::Entity::Puff && t.index < s.puffs.size())
            set_key(s.puffs[t.index], Section::Puff, t, v);
        else if (t.entity == Track::Entity::Light && t.index < s.lights.size())
            set_key(s.lights[t.index], Section::Light, t, v);
        else if (t.entity == Track::Entity::Sky)
            set_key(s.sky, Section::Sky, t, v);
    }
    const double elapsed = frame - double(scene.animation.start); // frames
    for (Puff &p : s.puffs) {
        if (p.evolve == 0)
            continue;
        if (p.loop > 0) {
            const int K = std::max(1, int(std::lround(p.evolve * p.loop / scene.animation.fps)));
            const double phase = std::fmod(std::fmod(elapsed, p.loop) + p.loop, p.loop) / p.loop; // [0, 1)
            p.noise_w = K * phase;
            p.noise_period = K;
        } else {
            p.noise_w = p.evolve * elapsed / scene.animation.fps;
            p.noise_period = 0;
        }
    }
    return s;
}

namespace {

[[noreturn]] void bad_frames(std::string_view spec, const std::string &why) {
    throw SceneError("--frames", 0, 0,
                     "'" + std::string(spec) + "': " + why + " (expected frames like 7, 1-48, 1-100:4 or 1,5,10-12)");
}

int parse_int(std::string_view spec, std::string_view text) {
    int v = 0;
    const char *b = text.data(), *e = text.data() + text.size();
    if (!text.empty() && *b == '+')
        ++b;
    const auto [ptr, ec] = std::from_chars(b, e, v);
    if (ec != std::errc() || ptr != e || b == e)
        bad_frames(spec, "'" + std::string(text) + "' is not a whole number");
    return v;
}

} // namespace

std::vector<int> parse_frames(std::string_view spec, double max_frames) {
    std::vector<int> frames;
    std::unordered_set<int> seen;
    double count = 0;
    if (spec.empty())
        bad_frames(spec, "empty");
    size_t start = 0;
    while (start <= spec.size()) {
        const size_t comma = std::min(spec.find(',', start), spec.size());
        std::string_view part = spec.substr(start, comma - start);
        if (part.empty())
            bad_frames(spec, "an empty item");
        int step = 1;
        if (const size_t colon = part.find(':'); colon != std::string_view::npos) {
            step = parse_int(spec, part.substr(colon + 1));
            if (step < 1)
                bad_frames(spec, "the step after ':' must be >= 1");
            part = part.substr(0, colon);
        }
        // A range is FIRST-LAST; a '-' at the start of a number is its sign.
        const size_t dash = part.find('-', 1);
        const int first = parse_int(spec, part.substr(0, dash));
        const int last = dash == std::string_view::npos ? first : parse_int(spec, part.substr(dash + 1));
        if (last < first)
            bad_frames(spec, std::to_string(last) + " is before " + std::to_string(first));
        // Counted before any is listed, over every item, so that no list takes long to read.
        count += std::floor((double(last) - double(first)) / step) + 1;
        if (count > max_frames)
            bad_frames(spec, "more than " + std::to_string(int64_t(max_frames)) + " frames");
        for (long f = first; f <= last; f += step)
            if (seen.insert(int(f)).second)
                frames.push_back(int(f));
        start = comma + 1;
    }
    return frames;
}

bool has_frame_field(std::string_view pattern) { return pattern.find('#') != std::string_view::npos; }

std::string frame_path(std::string_view pattern, int frame) {
    const size_t end = pattern.rfind('#');
    if (end == std::string_view::npos)
        return std::string(pattern);
    size_t begin = end;
    while (begin > 0 && pattern[begin - 1] == '#')
        --begin;
    const int width = int(end - begin + 1);
    char digits[32];
    std::snprintf(digits, sizeof digits, frame < 0 ? "-%0*d" : "%0*d", width, frame < 0 ? -frame : frame);
    return std::string(pattern.substr(0, begin)) + digits + std::string(pattern.substr(end + 1));
}

} // namespace pyroclast
