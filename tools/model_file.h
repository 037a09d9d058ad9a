// Reading a model file into 4-byte aligned memory and loading it, for the
// host tools (errors as exceptions with the path and the runtime's reason).
#pragma once

#include <cstdint>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

#include "rbd/model.h"

namespace rbd::tools {

struct ModelFile {
  std::vector<std::uint32_t> words;  // 4-byte aligned storage the Model points into
  std::size_t size = 0;
  rbd::Model model{};
  rbd::ModelCheck check{};
  rbd::Status status = rbd::Status::kInvalidArgument;

  const std::uint8_t* bytes() const { return reinterpret_cast<const std::uint8_t*>(words.data()); }

  // Reads `path`; throws only if it cannot be read. `status`/`check` tell
  // whether it is a valid model.
  explicit ModelFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) {
      throw std::runtime_error(path + ": cannot open");
    }
    const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    size = data.size();
    words.assign((size + 3) / 4 + 1, 0u);
    std::copy(data.begin(), data.end(), reinterpret_cast<char*>(words.data()));
    status = rbd::load_model(bytes(), size, &model, &check);
  }

  std::string describe_failure() const {
    std::string where;
    if (check.network >= 0) {
      where = check.network == 0 ? " in the encoder" : " in the decoder";
      if (check.layer >= 0) {
        where += ", layer " + std::to_string(check.layer);
      }
    }
    return std::string(rbd::status_name(status)) + ": " + (check.reason != nullptr ? check.reason : "") + where;
  }
};

}  // namespace rbd::tools
