// A library that breaks every flight rule the symbol check looks for; the
// check must reject it (test runtime_symbols_check_rejects_bad_library).
#include <cmath>
#include <cstdlib>
#include <stdexcept>

float rbd_bad_heap(int n) {
  float* p = new float[static_cast<unsigned>(n)];
  p[0] = std::atan2(static_cast<float>(n), 2.0f);
  const float r = p[0];
  delete[] p;
  void* q = std::malloc(4);
  std::free(q);
  if (n < 0) {
    throw std::runtime_error("bad");
  }
  return r;
}
