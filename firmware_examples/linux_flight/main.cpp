// rbd-linux-flight: a fixed-rate attitude loop on embedded Linux.
//
//   rbd-linux-flight MODEL FRAME_DIR [--rate HZ] [--predict N] [--no-wait]
//
// Every tick (default 10 Hz, absolute-time sleeps on CLOCK_MONOTONIC) it
// takes the next camera frame, estimates attitude, body rate and momentum
// from the last two frames with the flight predictor, predicts the next N
// attitudes (default 10) and publishes one JSON line on stdout. All memory is
// static: the model file, the arena, the frames and the output line.
#include <fcntl.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "camera.h"
#include "rbd/model.h"
#include "rbd/predictor.h"

namespace {

constexpr std::size_t kMaxModelBytes = 1u << 20;
constexpr std::size_t kArenaBytes = 160u * 1024u;  // the float32 prism model needs 123,136
constexpr std::size_t kMaxFrameBytes = 64u * 64u * 3u;
constexpr std::uint32_t kMaxPredict = 100;

alignas(8) std::uint8_t g_model_bytes[kMaxModelBytes];
alignas(8) std::uint8_t g_arena[kArenaBytes];
std::uint8_t g_frames[2][kMaxFrameBytes];
rbd::RigidBodyState g_future[kMaxPredict];
char g_line[16384];
char g_stdout_buffer[16384];
rbd::Model g_model;
rbd::Predictor g_predictor;

int fail(const char* what, const char* detail) {
  std::fprintf(stderr, "rbd-linux-flight: %s%s%s\n", what, detail[0] ? ": " : "", detail);
  return 1;
}

// Appends formatted text to g_line; false if it would not fit.
bool append(std::size_t* used, const char* fmt, double a, double b = 0, double c = 0, double d = 0) {
  const int n = std::snprintf(g_line + *used, sizeof g_line - *used, fmt, a, b, c, d);
  if (n < 0 || static_cast<std::size_t>(n) >= sizeof g_line - *used) {
    return false;
  }
  *used += static_cast<std::size_t>(n);
  return true;
}

void add_ns(timespec* t, long ns) {
  t->tv_nsec += ns;
  while (t->tv_nsec >= 1000000000L) {
    t->tv_nsec -= 1000000000L;
    ++t->tv_sec;
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr,
                 "usage: rbd-linux-flight MODEL FRAME_DIR [--rate HZ] [--predict N] [--no-wait]\n"
                 "  FRAME_DIR holds frame_00000.rgb, frame_00001.rgb, ... (raw H x W x 3 bytes)\n"
                 "  publishes one JSON line per frame from the second on: attitude, rate, momentum and\n"
                 "  the next N predicted attitudes; --no-wait runs as fast as possible (tests)\n");
    return 2;
  }
  double rate_hz = 10.0;
  std::uint32_t predict = 10;
  bool wait = true;
  for (int i = 3; i < argc; ++i) {
    if (std::strcmp(argv[i], "--rate") == 0 && i + 1 < argc) {
      rate_hz = std::strtod(argv[++i], nullptr);
    } else if (std::strcmp(argv[i], "--predict") == 0 && i + 1 < argc) {
      predict = static_cast<std::uint32_t>(std::strtoul(argv[++i], nullptr, 10));
    } else if (std::strcmp(argv[i], "--no-wait") == 0) {
      wait = false;
    } else {
      return fail("unknown argument", argv[i]);
    }
  }
  if (!(rate_hz > 0.0 && rate_hz <= 1000.0) || predict < 1 || predict > kMaxPredict) {
    return fail("--rate must be in (0, 1000] and --predict in [1, 100]", "");
  }
  std::setvbuf(stdout, g_stdout_buffer, _IOLBF, sizeof g_stdout_buffer);

  // POSIX read into the static buffer: no stdio stream, no allocation.
  const int fd = ::open(argv[1], O_RDONLY);
  if (fd < 0) {
    return fail("cannot open the model", argv[1]);
  }
  std::size_t size = 0;
  for (;;) {
    const ssize_t n = ::read(fd, g_model_bytes + size, kMaxModelBytes - size);
    if (n <= 0) {
      break;
    }
    size += static_cast<std::size_t>(n);
    if (size == kMaxModelBytes) {
      break;
    }
  }
  std::uint8_t extra = 0;
  const bool too_big = size == kMaxModelBytes && ::read(fd, &extra, 1) > 0;
  ::close(fd);
  if (too_big) {
    return fail("model file larger than the static buffer", argv[1]);
  }
  rbd::ModelCheck why{};
  rbd::Status st = rbd::load_model(g_model_bytes, size, &g_model, &why);
  if (st != rbd::Status::kOk) {
    return fail("invalid model", why.reason);
  }
  st = g_predictor.init(g_model, g_arena, sizeof g_arena);
  if (st != rbd::Status::kOk) {
    return fail("predictor", rbd::status_name(st));
  }
  const std::size_t frame_bytes = static_cast<std::size_t>(g_model.image_height) * g_model.image_width * g_model.image_channels;
  if (frame_bytes > kMaxFrameBytes) {
    return fail("the model's images are larger than the static frame buffers", "");
  }
  rbd_flight::Camera camera{};
  if (!rbd_flight::camera_open(&camera, argv[2]) || !rbd_flight::camera_next_frame(&camera, g_frames[0], frame_bytes)) {
    return fail("no first frame in", argv[2]);
  }
  const long period_ns = static_cast<long>(1e9 / rate_hz);
  timespec next{};
  clock_gettime(CLOCK_MONOTONIC, &next);
  std::uint32_t tick = 0;
  int previous = 0;
  for (;;) {
    if (wait) {
      add_ns(&next, period_ns);
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr) == EINTR) {
      }
    }
    const int current = previous ^ 1;
    if (!rbd_flight::camera_next_frame(&camera, g_frames[current], frame_bytes)) {
      break;  // end of the recording
    }
    ++tick;
    rbd::EstimatedState s{};
    st = g_predictor.estimate_state(g_frames[previous], g_frames[current], frame_bytes, &s);
    if (st == rbd::Status::kOk) {
      st = g_predictor.rollout(s.state(), predict, g_future, kMaxPredict);
    }
    std::size_t used = 0;
    bool fits = append(&used, "{\"tick\": %.0f, \"status\": \"", tick);
    if (fits) {
      const int n = std::snprintf(g_line + used, sizeof g_line - used, "%s\"", rbd::status_name(st));
      fits = n > 0 && static_cast<std::size_t>(n) < sizeof g_line - used;
      used += fits ? static_cast<std::size_t>(n) : 0;
    }
    if (fits && st == rbd::Status::kOk) {
      const rbd::Quat& q = s.inertial_q_body;
      fits = append(&used, ", \"q\": [%.9g, %.9g, %.9g, %.9g]", q.w, q.x, q.y, q.z) &&
             append(&used, ", \"omega\": [%.9g, %.9g, %.9g]", s.omega_body.x, s.omega_body.y, s.omega_body.z) &&
             append(&used, ", \"pi\": [%.9g, %.9g, %.9g], \"predicted_q\": [", s.pi_body.x, s.pi_body.y, s.pi_body.z);
      for (std::uint32_t k = 0; fits && k < predict; ++k) {
        const rbd::Quat& p = g_future[k].inertial_q_body;
        fits = append(&used, k == 0 ? "[%.9g, %.9g, %.9g, %.9g]" : ", [%.9g, %.9g, %.9g, %.9g]", p.w, p.x, p.y, p.z);
      }
      fits = fits && append(&used, "]", 0);
    }
    if (!fits || !append(&used, "}\n", 0)) {
      return fail("output line overflow", "");
    }
    std::fwrite(g_line, 1, used, stdout);
    previous = current;
  }
  std::fflush(stdout);
  return 0;
}
