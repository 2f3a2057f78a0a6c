// OpenVDB's one-time registration of grid types, for the translation units that use it.
#pragma once

namespace pyroclast {

/// Calls openvdb::initialize() once per process, from any thread.
void initialize_openvdb();

} // namespace pyroclast
