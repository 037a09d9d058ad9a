// The one place the runtime includes FlatBuffers: the generated reader for
// runtime/schema/rbd_model.fbs. FlatBuffers' asserts are debug checks of
// accessor misuse; the runtime verifies every buffer before it reads it, so
// they compile to nothing (no __assert_func, no abort path in flight code).
#pragma once

#define FLATBUFFERS_ASSERT(x) static_cast<void>(0)
#include "rbd_model_generated.h"
