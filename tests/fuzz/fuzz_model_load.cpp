// libFuzzer harness: model verification alone. The input bytes are a model
// file (.rbdm); they go through rbd::load_model and nothing is run
// (fuzz_model_run runs what verifies).
//
// The property (rbd_fuzz::load_and_check, fuzz_common.h): load_model never
// reads outside the buffer, returns kOk or a model status and says why in
// ModelCheck, the C API agrees, a misaligned buffer is refused, and an
// accepted model asks for an arena within the limits. At start-up: a null
// buffer or model, and a length above FlatBuffers' 2 GiB limit, are refused
// before any byte is read.
#include <cstddef>
#include <cstdint>

#include "fuzz_common.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  alignas(16) static const std::uint8_t kEight[8] = {};
  rbd::Model model{};
  RBD_FUZZ_CHECK(rbd::load_model(nullptr, 64u, &model) == rbd::Status::kModelBufferInvalid,
                 "load_model accepted a null buffer");
  RBD_FUZZ_CHECK(rbd::load_model(kEight, sizeof kEight, nullptr) == rbd::Status::kInvalidArgument,
                 "load_model accepted a null model");
  // Only the length is wrong: reading past the 8 bytes would be an AddressSanitizer report.
  RBD_FUZZ_CHECK(rbd::load_model(kEight, std::size_t{1} << 32, &model) == rbd::Status::kModelBufferInvalid,
                 "load_model accepted a length above 2 GiB");
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  rbd_fuzz::LoadedModel loaded;
  rbd_fuzz::load_and_check(data, size, &loaded);
  return 0;
}
