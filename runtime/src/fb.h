// The one place the runtime includes FlatBuffers: the generated reader for
// runtime/schema/rbd_model.fbs. FlatBuffers' asserts are debug checks of
// accessor misuse; the runtime verifies every buffer before it reads it, so
// they compile to nothing (no __assert_func, no abort path in flight code).
#pragma once

// FlatBuffers' configuration hook is a macro by its definition.
#define FLATBUFFERS_ASSERT(x) static_cast<void>(0)  // NOLINT(cppcoreguidelines-macro-usage)
#include "rbd_model_generated.h"
