// Scene files (TOML, scene formats 1 and 2): reading with full validation, overrides, and writing the
// resolved scene back.
#pragma once

#include "pyroclast/error.h"
#include "pyroclast/scene.h"
#include "pyroclast/scene_keys.h"

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace pyroclast {

/// Reads and validates the scene file at `path`, after applying `overrides` (each
/// "TABLE.KEY=VALUE", "puff.N.KEY=VALUE" or "light.N.KEY=VALUE" with N from 1, the value
/// written as in TOML, a bare word taken as a string). Every default is filled in.
/// Throws SceneError naming the file, line and column (or the override) and what was expected.
Scene load_scene(const std::filesystem::path &path, const std::vector<std::string> &overrides = {});

/// As load_scene, from TOML text; `source_name` names it in errors, and [[volume]] files with
/// relative paths are found from `base_dir` (empty: the current folder).
Scene parse_scene(std::string_view toml_text, std::string_view source_name,
                  const std::vector<std::string> &overrides = {}, const std::filesystem::path &base_dir = {});

/// The scene as a complete TOML document, every key written out (what `pyroclast check`
/// prints and what images carry as metadata). Reading it back gives the same scene.
std::string to_toml(const Scene &scene);

/// A key's value as the scene file writes it ("0.5", "[ 1.0, 2.0, 3.0 ]", "'lit'"): what
/// --set takes; "" for an unset optional key.
std::string toml_text(const KeyValue &v);

/// The same document as JSON.
std::string to_json(const Scene &scene);

/// The valid name closest to `name` by edit distance, or "" when none is close enough to be a
/// likely typo.
std::string closest_name(std::string_view name, const std::vector<std::string_view> &valid);

} // namespace pyroclast
