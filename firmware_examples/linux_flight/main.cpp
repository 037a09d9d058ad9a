// rbd-linux-flight: a fixed-rate attitude loop on embedded Linux that keeps
// publishing through camera faults.
//
//   rbd-linux-flight MODEL FRAME_DIR [--rate HZ] [--predict N] [--no-wait]
//                    [--max-missing K] [--ticks N] [--loop-recording] [--summary]
//                    [--estimator filter|two-frame]
//
// Tick i (default 10 Hz, absolute-time sleeps on CLOCK_MONOTONIC) takes
// camera frame i and publishes one JSON line on stdout: attitude, body rate,
// momentum and the next N predicted attitudes (default 10), by one of two
// estimators:
//   - filter (the default): the runtime's attitude tracker (a multiplicative
//     EKF, acquired by a batch fit of the first frames). Each good frame is
//     encoded and fused (or gated out); a bad frame (missing, wrong size,
//     unreadable, late, or refused by the encoder) propagates the filter
//     alone. Before the body is acquired a line says so.
//   - two-frame: the state from two consecutive good frames
//     (Predictor::estimate_state); a bad frame is bridged by dead reckoning,
//     the last state propagated by the model's dynamics, one frame period per
//     tick, until two consecutive good frames give an estimate again.
// All memory is static: the model file, the arena, the tracker, the frames,
// the histogram and the output line. README.md describes the lines and the
// rules.
#include <fcntl.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "camera.h"
#include "flight_clock.h"
#include "json_line.h"
#include "latency_histogram.h"
#include "process_memory.h"
#include "rbd/attitude_tracker.h"
#include "rbd/dynamics.h"
#include "rbd/model.h"
#include "rbd/predictor.h"

namespace {

using rbd_flight::FrameStatus;

constexpr std::size_t kMaxModelBytes = 1u << 20;
constexpr std::size_t kArenaBytes = 160u * 1024u;  // the float32 prism model needs 123,136
constexpr std::size_t kMaxFrameBytes = 64u * 64u * 3u;
constexpr std::uint32_t kMaxPredict = 100;

alignas(8) std::uint8_t g_model_bytes[kMaxModelBytes];
alignas(8) std::uint8_t g_arena[kArenaBytes];
std::uint8_t g_frames[2][kMaxFrameBytes];
rbd::RigidBodyState g_future[kMaxPredict];
char g_line_text[16384];
char g_stdout_buffer[16384];
rbd::Model g_model;
rbd::Predictor g_predictor;
rbd::TrackerConfig g_tracker_config;  // g_predictor.tracker_config(): the model's noise
rbd::AttitudeTracker g_tracker;       // about 1.5 KB, static like every other buffer
rbd_flight::LatencyHistogram g_latency;

const char kUsage[] =
    "usage: rbd-linux-flight MODEL FRAME_DIR [--rate HZ] [--predict N] [--no-wait]\n"
    "                        [--max-missing K] [--ticks N] [--loop-recording] [--summary]\n"
    "                        [--estimator filter|two-frame]\n"
    "  FRAME_DIR holds frame_00000.rgb, frame_00001.rgb, ... (raw H x W x 3 bytes); an optional\n"
    "  frame_NNNNN.delay_us holds the microseconds the camera takes to deliver that frame\n"
    "  tick i takes frame i and publishes one JSON line: attitude, rate, momentum and the next\n"
    "  N predicted attitudes, or why there is no state yet\n"
    "  --estimator filter     (default) the attitude filter: each good frame is fused or gated\n"
    "                         out (\"measurement\"), a bad frame (missing, wrong_size, unreadable,\n"
    "                         late, or refused by the encoder: \"fault\") propagates it alone;\n"
    "                         \"mode\": \"acquiring\" (no state) until the batch fit of the first\n"
    "                         consecutive good frames acquires the body, then \"tracking\"\n"
    "  --estimator two-frame  the state from two consecutive good frames; a bad frame gives\n"
    "                         \"mode\": \"dead_reckoning\" and its \"fault\": the last state\n"
    "                         propagated by the model's dynamics, until two consecutive good\n"
    "                         frames re-acquire (the first of them: \"fault\": \"reacquiring\")\n"
    "  --rate HZ          ticks per second, (0, 1000] (default 10); a frame not delivered\n"
    "                     within its tick's period is late\n"
    "  --predict N        predicted attitudes per line, [1, 100] (default 10)\n"
    "  --no-wait          never sleep: a simulated clock takes the waits and the camera's\n"
    "                     delays (fast, reproducible runs)\n"
    "  --max-missing K    the recording ends at K consecutive missing frames, K >= 1\n"
    "                     (default 3); a shorter gap is dead-reckoned\n"
    "  --ticks N          stop after N ticks (ticks 0 to N-1), N >= 1\n"
    "  --loop-recording   after the last frame continue with frame 0 (with --ticks: soak runs)\n"
    "  --summary          at the end, one JSON line on stderr: ticks, faults, overruns, tick\n"
    "                     latency (max, p99), resident memory and, with the filter, its counts\n";

enum class Estimator : std::uint8_t { kFilter, kTwoFrame };

struct Options {
  const char* model_path = nullptr;
  const char* frame_dir = nullptr;
  double rate_hz = 10.0;
  std::uint32_t predict = 10;
  bool wait = true;
  std::uint32_t max_missing = 3;
  std::uint64_t max_ticks = 0;  // 0: until the recording ends
  bool loop_recording = false;
  bool summary = false;
  Estimator estimator = Estimator::kFilter;
};

// What the loop remembers from one tick to the next.
struct Track {
  int previous_slot = 0;             // g_frames slot of the last good frame
  bool previous_frame_good = false;  // the frame of the previous tick was good
  bool have_state = false;
  rbd::RigidBodyState state{};  // after tick t: the state at frame t - 1 (as published)
  std::uint32_t age = 0;        // frame periods `state` has been propagated since its estimate
  bool any_good_frame = false;
};

// The faults a line can carry: the frame statuses but kOk and kEnd, and reacquiring.
constexpr int kReacquiring = rbd_flight::kFrameStatusCount;
constexpr int kFaultKinds = rbd_flight::kFrameStatusCount + 1;

// The filter's outcomes over the run (the tracker's own counts restart with it).
struct FilterCounts {
  std::uint64_t acquisitions = 0;  // batch fits that (re)started the filter
  std::uint64_t accepted = 0;      // measurements fused
  std::uint64_t gated = 0;         // measurements gated out
  std::uint64_t refused = 0;       // good frames that filter_update refused (the encoder's status)
  std::uint64_t restarts = 0;      // the filter could not be propagated: the tracker started again
};

struct Counters {
  std::uint64_t ticks = 0;
  std::uint64_t lines = 0;
  std::uint64_t estimates = 0;
  std::uint64_t dead_reckoned = 0;
  std::uint64_t without_state = 0;
  std::uint64_t runtime_errors = 0;  // lines whose status is not ok
  std::uint64_t overruns = 0;
  std::uint64_t faults[kFaultKinds] = {};
  FilterCounts filter;
  rbd_flight::ResidentMemory memory_after_first_tick{-1, -1, -1};
};

std::size_t frame_bytes() {
  return static_cast<std::size_t>(g_model.image_height) * g_model.image_width * g_model.image_channels;
}

int fail(const char* what, const char* detail) {
  std::fprintf(stderr, "rbd-linux-flight: %s%s%s\n", what, detail[0] ? ": " : "", detail);
  return 1;
}

// A whole decimal number in [min, max].
bool parse_uint(const char* text, std::uint64_t min, std::uint64_t max, std::uint64_t* value) {
  if (text[0] < '0' || text[0] > '9') {
    return false;
  }
  char* end = nullptr;
  const unsigned long long v = std::strtoull(text, &end, 10);
  if (*end != '\0' || v < min || v > max) {
    return false;
  }
  *value = v;
  return true;
}

// A flag without a value: false if `flag` is none of them.
bool parse_switch(const char* flag, Options* o) {
  if (std::strcmp(flag, "--no-wait") == 0) {
    o->wait = false;
  } else if (std::strcmp(flag, "--loop-recording") == 0) {
    o->loop_recording = true;
  } else if (std::strcmp(flag, "--summary") == 0) {
    o->summary = true;
  } else {
    return false;
  }
  return true;
}

enum class Parsed { kOk, kBadValue, kUnknown };

Parsed bad_value(const char* what, const char* value) {
  static_cast<void>(fail(what, value));
  return Parsed::kBadValue;
}

bool parse_estimator(const char* text, Estimator* estimator) {
  if (std::strcmp(text, "filter") == 0) {
    *estimator = Estimator::kFilter;
  } else if (std::strcmp(text, "two-frame") == 0) {
    *estimator = Estimator::kTwoFrame;
  } else {
    return false;
  }
  return true;
}

// A flag with a value (a message for a bad value).
Parsed parse_valued(const char* flag, const char* value, Options* o) {
  std::uint64_t n = 0;
  if (std::strcmp(flag, "--estimator") == 0) {
    if (!parse_estimator(value, &o->estimator)) {
      return bad_value("--estimator must be filter or two-frame", value);
    }
  } else if (std::strcmp(flag, "--rate") == 0) {
    char* end = nullptr;
    o->rate_hz = std::strtod(value, &end);
    if (*end != '\0' || !(o->rate_hz > 0.0 && o->rate_hz <= 1000.0)) {
      return bad_value("--rate must be a number in (0, 1000]", value);
    }
  } else if (std::strcmp(flag, "--predict") == 0) {
    if (!parse_uint(value, 1, kMaxPredict, &n)) {
      return bad_value("--predict must be a whole number in [1, 100]", value);
    }
    o->predict = static_cast<std::uint32_t>(n);
  } else if (std::strcmp(flag, "--max-missing") == 0) {
    if (!parse_uint(value, 1, 1000, &n)) {
      return bad_value("--max-missing must be a whole number in [1, 1000]", value);
    }
    o->max_missing = static_cast<std::uint32_t>(n);
  } else if (std::strcmp(flag, "--ticks") == 0) {
    if (!parse_uint(value, 1, ~std::uint64_t{0} >> 8u, &n)) {
      return bad_value("--ticks must be a whole number >= 1", value);
    }
    o->max_ticks = n;
  } else {
    return Parsed::kUnknown;
  }
  return Parsed::kOk;
}

// 0: options parsed; -1: --help printed; otherwise the exit code (after a message).
int parse_options(int argc, char** argv, Options* o) {
  if (argc >= 2 && (std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0)) {
    std::fputs(kUsage, stdout);
    return -1;
  }
  if (argc < 3) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  o->model_path = argv[1];
  o->frame_dir = argv[2];
  for (int i = 3; i < argc; ++i) {
    if (parse_switch(argv[i], o)) {
      continue;
    }
    const Parsed parsed = i + 1 < argc ? parse_valued(argv[i], argv[i + 1], o) : Parsed::kUnknown;
    if (parsed == Parsed::kBadValue) {
      return 1;
    }
    if (parsed == Parsed::kUnknown) {
      return fail(i + 1 == argc ? "unknown argument, or a flag without its value" : "unknown argument", argv[i]);
    }
    ++i;
  }
  return 0;
}

// The model file into g_model_bytes (POSIX read: no stdio stream, no
// allocation), then the model check and the predictor. 0 or the exit code.
int load_model(const char* path) {
  const int fd = ::open(path, O_RDONLY);
  if (fd < 0) {
    return fail("cannot open the model", path);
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
    return fail("model file larger than the static buffer", path);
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
  return 0;
}

// ", "q": [..], "omega": [..], "pi": [..], "predicted_q": [[..], ..]" of a state and its predictions.
void append_state(rbd_flight::JsonLine* line, const rbd::Quat& q, const rbd::Vec3& omega_body,
                  const rbd::Vec3& pi_body, std::uint32_t predict) {
  line_append(line, ", \"q\": ");
  line_append_quat(line, q);
  line_append(line, ", \"omega\": ");
  line_append_vec3(line, omega_body);
  line_append(line, ", \"pi\": ");
  line_append_vec3(line, pi_body);
  line_append(line, ", \"predicted_q\": [");
  for (std::uint32_t k = 0; k < predict; ++k) {
    line_append(line, k == 0 ? "" : ", ");
    line_append_quat(line, g_future[k].inertial_q_body);
  }
  line_append(line, "]");
}

void begin_line(rbd_flight::JsonLine* line, std::uint64_t tick, rbd::Status st) {
  line_append(line, "{\"tick\": %llu, \"status\": \"%s\"", static_cast<unsigned long long>(tick),
              rbd::status_name(st));
}

// Moves the state on by one frame period (the model's dt); the state is lost if that fails.
rbd::Status advance_state(Track* track) {
  rbd::RigidBodyState next{};
  const rbd::Status st = g_predictor.rollout(track->state, 1, &next, 1);
  if (st == rbd::Status::kOk) {
    track->state = next;
    ++track->age;
  } else {
    track->have_state = false;
  }
  return st;
}

// Two consecutive good frames: today's line (estimate and rollout), or the
// runtime's status alone. On a runtime error the last state moves on a
// period, so that dead reckoning later stays on the frame timeline.
rbd::Status estimate_tick(std::uint64_t tick, int slot, std::uint32_t predict, Track* track, Counters* counters,
                          rbd_flight::JsonLine* line) {
  rbd::EstimatedState s{};
  rbd::Status st = g_predictor.estimate_state(g_frames[track->previous_slot], g_frames[slot], frame_bytes(), &s);
  if (st == rbd::Status::kOk) {
    track->state = s.state();
    track->have_state = true;
    track->age = 0;
    st = g_predictor.rollout(s.state(), predict, g_future, kMaxPredict);
  } else if (track->have_state) {
    static_cast<void>(advance_state(track));
  }
  begin_line(line, tick, st);
  if (st == rbd::Status::kOk) {
    append_state(line, s.inertial_q_body, s.omega_body, s.pi_body, predict);
    ++counters->estimates;
  }
  line_append(line, "}\n");
  return st;
}

// A tick without an estimate (`fault`: a frame status, or kReacquiring).
// With a state: dead reckoning. Without: the fault alone.
rbd::Status dead_reckoning_tick(std::uint64_t tick, int fault, std::uint32_t predict, Track* track,
                                Counters* counters, rbd_flight::JsonLine* line) {
  const char* fault_name =
      fault == kReacquiring ? "reacquiring" : rbd_flight::frame_status_name(static_cast<FrameStatus>(fault));
  ++counters->faults[fault];
  rbd::Status st = rbd::Status::kOk;
  if (track->have_state) {
    st = advance_state(track);
  }
  if (!track->have_state) {
    begin_line(line, tick, st);
    line_append(line, ", \"mode\": \"no_state\", \"fault\": \"%s\"}\n", fault_name);
    ++counters->without_state;
    return st;
  }
  st = g_predictor.rollout(track->state, predict, g_future, kMaxPredict);
  begin_line(line, tick, st);
  line_append(line, ", \"mode\": \"dead_reckoning\", \"fault\": \"%s\", \"age\": %u", fault_name, track->age);
  if (st == rbd::Status::kOk) {
    const rbd::Vec3 omega_body = rbd::body_angular_velocity_from_momentum(track->state.pi_body, g_model.inertia.J_inv);
    append_state(line, track->state.inertial_q_body, omega_body, track->state.pi_body, predict);
  }
  line_append(line, "}\n");
  ++counters->dead_reckoned;
  return st;
}

// One tick's line (empty for the first good frame when there is no state:
// nothing to publish yet) and the track for the next tick; the status of the line.
rbd::Status process_frame(FrameStatus frame, std::uint64_t tick, int slot, std::uint32_t predict, Track* track,
                          Counters* counters, rbd_flight::JsonLine* line) {
  const bool good = frame == FrameStatus::kOk;
  rbd::Status st = rbd::Status::kOk;
  if (good && track->previous_frame_good) {
    st = estimate_tick(tick, slot, predict, track, counters, line);
  } else if (!good || track->have_state) {
    st = dead_reckoning_tick(tick, good ? kReacquiring : static_cast<int>(frame), predict, track, counters, line);
  }
  track->previous_frame_good = good;
  if (good) {
    track->previous_slot = slot;
    track->any_good_frame = true;
  }
  return st;
}

// The filter estimator (--estimator filter).

// The tracker with the model's configuration (the calibrated attitude noise
// where the model file has one). 0 or the exit code.
int start_tracker() {
  g_tracker_config = g_predictor.tracker_config();
  const rbd::Status st = g_predictor.filter_init(g_tracker_config, &g_tracker);
  return st == rbd::Status::kOk ? 0 : fail("attitude tracker", rbd::status_name(st));
}

// What the tracker made of one tick's frame.
struct FilterStep {
  rbd::Status status;                // of the propagation through a bad frame; kOk otherwise
  const char* fault;                 // why the frame was not measured; null where it was
  bool tracked_before;               // the body was acquired before this frame
  bool acquired_now;                 // a batch fit (re)started the filter at this frame
  rbd::FilterInnovation innovation;  // of a measured frame
};

// A good frame is fused (filter_update); a bad one, or one the runtime
// refuses (the encoder's status), only propagates the filter (filter_skip).
// A propagation that fails loses the body: the tracker starts again.
FilterStep filter_step(FrameStatus frame, int slot, Counters* counters) {
  FilterStep step{rbd::Status::kOk, nullptr, g_tracker.acquired, false, rbd::FilterInnovation{}};
  if (frame == FrameStatus::kOk) {
    const std::uint32_t acquisitions = g_tracker.acquisitions;
    const rbd::Status st =
        g_predictor.filter_update(g_frames[slot], frame_bytes(), g_tracker_config, &g_tracker, &step.innovation);
    if (st == rbd::Status::kOk) {
      step.acquired_now = g_tracker.acquisitions != acquisitions;
      return step;
    }
    step.fault = rbd::status_name(st);
    ++counters->filter.refused;
  } else {
    step.fault = rbd_flight::frame_status_name(frame);
    ++counters->faults[static_cast<int>(frame)];
  }
  step.status = g_predictor.filter_skip(g_tracker_config, &g_tracker);
  if (step.status != rbd::Status::kOk) {
    static_cast<void>(g_predictor.filter_init(g_tracker_config, &g_tracker));  // the config passed at the start
    ++counters->filter.restarts;
  }
  return step;
}

// The frame was tested against the filter's prediction (its innovation is
// the filter's): measured while the body was tracked.
bool innovation_tested(const FilterStep& step) { return step.fault == nullptr && step.tracked_before; }

void count_filter_step(const FilterStep& step, FilterCounts* counts) {
  counts->acquisitions += step.acquired_now ? 1u : 0u;
  if (innovation_tested(step)) {
    ++(step.innovation.accepted ? counts->accepted : counts->gated);
  }
}

// "none" (not measured: `fault` says why), "fit" (kept for the acquisition
// fit), "acquired" (the fit (re)started the filter at this frame),
// "accepted" or "gated" (fused, or gated out).
const char* measurement_name(const FilterStep& step) {
  if (step.fault != nullptr) {
    return "none";
  }
  if (step.acquired_now) {
    return "acquired";
  }
  if (!step.tracked_before) {
    return "fit";
  }
  return step.innovation.accepted ? "accepted" : "gated";
}

// ", "measurement": .., "fault" or "mahalanobis2": .., "acquisitions": .., "gated": .." of a filter line.
void append_measurement(rbd_flight::JsonLine* line, const FilterStep& step, const FilterCounts& counts) {
  line_append(line, ", \"measurement\": \"%s\"", measurement_name(step));
  if (step.fault != nullptr) {
    line_append(line, ", \"fault\": \"%s\"", step.fault);
  } else if (innovation_tested(step)) {
    line_append(line, ", \"mahalanobis2\": ");
    rbd_flight::line_append_float(line, step.innovation.mahalanobis2);
  }
  line_append(line, ", \"acquisitions\": %llu, \"gated\": %llu", static_cast<unsigned long long>(counts.acquisitions),
              static_cast<unsigned long long>(counts.gated));
}

// ", "att_var": [..]": the diagonal of the filter's attitude-error covariance (rad^2, body axes).
void append_attitude_variance(rbd_flight::JsonLine* line) {
  line_append(line, ", \"att_var\": ");
  line_append_vec3(line, rbd::Vec3{g_tracker.filter.P[0][0], g_tracker.filter.P[1][1], g_tracker.filter.P[2][2]});
}

// One tick of the filter: its step on the frame, then a line. Acquiring:
// the measurement and how many frames the fit holds, no state. Tracking:
// the filter's state at this frame and its rollout (without the numbers on
// a runtime error).
rbd::Status filter_tick(FrameStatus frame, std::uint64_t tick, int slot, std::uint32_t predict, Counters* counters,
                        rbd_flight::JsonLine* line) {
  const FilterStep step = filter_step(frame, slot, counters);
  count_filter_step(step, &counters->filter);
  rbd::EstimatedState s{};
  const rbd::Status state_st = g_predictor.filter_state(g_tracker, &s);
  const bool tracking = state_st != rbd::Status::kNotInitialised;
  rbd::Status st = step.status == rbd::Status::kOk && tracking ? state_st : step.status;
  if (st == rbd::Status::kOk && tracking) {
    st = g_predictor.filter_predict(g_tracker, predict, g_future, kMaxPredict);
  }
  begin_line(line, tick, st);
  line_append(line, ", \"mode\": \"%s\"", tracking ? "tracking" : "acquiring");
  append_measurement(line, step, counters->filter);
  if (!tracking) {
    line_append(line, ", \"fit_frames\": %u}\n", g_tracker.history_count);
    ++counters->without_state;
    return st;
  }
  line_append(line, ", \"since_update\": %u", g_tracker.filter.steps_since_update);
  if (st == rbd::Status::kOk) {
    append_attitude_variance(line);
    append_state(line, s.inertial_q_body, s.omega_body, s.pi_body, predict);
  }
  line_append(line, "}\n");
  ++(step.fault == nullptr ? counters->estimates : counters->dead_reckoned);
  return st;
}

void print_summary(const Counters& c, bool filter, std::int64_t period_ns, std::int64_t wall_ns) {
  const rbd_flight::ResidentMemory last = rbd_flight::read_resident_memory();
  std::fprintf(stderr,
               "{\"summary\": {\"ticks\": %llu, \"lines\": %llu, \"estimates\": %llu, \"dead_reckoned\": %llu, "
               "\"no_state\": %llu, \"runtime_errors\": %llu, \"faults\": {\"missing\": %llu, \"wrong_size\": %llu, "
               "\"unreadable\": %llu, \"late\": %llu, \"reacquiring\": %llu}, \"overruns\": %llu, \"period_ns\": %lld, "
               "\"tick_latency_ns\": {\"max\": %lld, \"p99\": %lld}, \"wall_ns\": %lld, "
               "\"rss_kib\": {\"first\": %lld, \"last\": %lld, \"hwm\": %lld}, "
               "\"anon_kib\": {\"first\": %lld, \"last\": %lld}",
               static_cast<unsigned long long>(c.ticks), static_cast<unsigned long long>(c.lines),
               static_cast<unsigned long long>(c.estimates), static_cast<unsigned long long>(c.dead_reckoned),
               static_cast<unsigned long long>(c.without_state), static_cast<unsigned long long>(c.runtime_errors),
               static_cast<unsigned long long>(c.faults[static_cast<int>(FrameStatus::kMissing)]),
               static_cast<unsigned long long>(c.faults[static_cast<int>(FrameStatus::kWrongSize)]),
               static_cast<unsigned long long>(c.faults[static_cast<int>(FrameStatus::kUnreadable)]),
               static_cast<unsigned long long>(c.faults[static_cast<int>(FrameStatus::kLate)]),
               static_cast<unsigned long long>(c.faults[kReacquiring]), static_cast<unsigned long long>(c.overruns),
               static_cast<long long>(period_ns), static_cast<long long>(g_latency.max_ns),
               static_cast<long long>(rbd_flight::histogram_percentile_ns(g_latency, 99)),
               static_cast<long long>(wall_ns), static_cast<long long>(c.memory_after_first_tick.rss_kib),
               static_cast<long long>(last.rss_kib), static_cast<long long>(last.hwm_kib),
               static_cast<long long>(c.memory_after_first_tick.anon_kib), static_cast<long long>(last.anon_kib));
  if (filter) {
    const FilterCounts& f = c.filter;
    std::fprintf(stderr,
                 ", \"filter\": {\"acquisitions\": %llu, \"accepted\": %llu, \"gated\": %llu, \"refused\": %llu, "
                 "\"restarts\": %llu}",
                 static_cast<unsigned long long>(f.acquisitions), static_cast<unsigned long long>(f.accepted),
                 static_cast<unsigned long long>(f.gated), static_cast<unsigned long long>(f.refused),
                 static_cast<unsigned long long>(f.restarts));
  }
  std::fputs("}}\n", stderr);
}

// Touches kStackPrefaultBytes of stack below the caller's frame.
constexpr std::size_t kStackPrefaultBytes = 64u * 1024u;
__attribute__((noinline)) void prefault_stack() {
  volatile std::uint8_t stack[kStackPrefaultBytes];
  for (std::size_t i = 0; i < sizeof stack; i += 512u) {
    stack[i] = 0;
  }
}

// The filter's work on blank frames: the acquisition fit, a filter step, a
// skip and a rollout; then the tracker starts again.
void rehearse_filter(std::uint32_t predict) {
  for (std::uint32_t i = 0; i <= g_tracker_config.acquire_frames; ++i) {
    rbd::FilterInnovation innovation{};
    static_cast<void>(g_predictor.filter_update(g_frames[0], frame_bytes(), g_tracker_config, &g_tracker, &innovation));
  }
  static_cast<void>(g_predictor.filter_skip(g_tracker_config, &g_tracker));
  rbd::EstimatedState s{};
  static_cast<void>(g_predictor.filter_state(g_tracker, &s));
  static_cast<void>(g_predictor.filter_predict(g_tracker, predict, g_future, kMaxPredict));
  rbd_flight::JsonLine line{g_line_text, sizeof g_line_text, 0, false};
  rbd_flight::line_append_float(&line, s.pi_body.x);
  static_cast<void>(g_predictor.filter_init(g_tracker_config, &g_tracker));  // as start_tracker() left it
}

// Makes the memory of the loop resident before tick 0, so that it stays the
// same from the first tick on: every static buffer and some stack are
// touched, and a tick's work is rehearsed on blank frames (an estimate, a
// rollout and a line formatted but not written; with the filter, its steps
// too) for the code and the C library's data it touches. The rehearsal
// changes nothing the loop reads.
void prefault_memory(std::uint32_t predict, Estimator estimator) {
  prefault_stack();
  std::memset(g_frames, 0, sizeof g_frames);
  std::memset(g_line_text, 0, sizeof g_line_text);
  std::memset(g_stdout_buffer, 0, sizeof g_stdout_buffer);
  std::memset(static_cast<void*>(g_future), 0, sizeof g_future);
  std::memset(static_cast<void*>(&g_latency), 0, sizeof g_latency);
  static_cast<void>(rbd_flight::read_resident_memory());  // its buffer
  rbd::EstimatedState s{};
  static_cast<void>(g_predictor.estimate_state(g_frames[0], g_frames[1], frame_bytes(), &s));
  static_cast<void>(g_predictor.rollout(s.state(), predict, g_future, kMaxPredict));
  rbd_flight::JsonLine line{g_line_text, sizeof g_line_text, 0, false};
  begin_line(&line, 0, rbd::Status::kOk);
  append_state(&line, s.inertial_q_body, s.omega_body, s.pi_body, predict);
  if (estimator == Estimator::kFilter) {
    rehearse_filter(predict);
  }
}

// The loop between ticks.
struct Loop {
  const Options* options;
  rbd_flight::Camera* camera;
  rbd_flight::FlightClock clock;
  std::int64_t period_ns;
  std::int64_t t0;
  rbd_flight::JsonLine line;
  Track track;
  Counters counters;
};

enum class TickEnd { kNext, kEndOfRecording, kLineOverflow };

// The tick's line by the chosen estimator.
rbd::Status run_estimator(FrameStatus frame, std::uint64_t tick, int slot, Loop* loop, Counters* counters) {
  const std::uint32_t predict = loop->options->predict;
  if (loop->options->estimator == Estimator::kTwoFrame) {
    return process_frame(frame, tick, slot, predict, &loop->track, counters, &loop->line);
  }
  loop->track.any_good_frame = loop->track.any_good_frame || frame == FrameStatus::kOk;
  return filter_tick(frame, tick, slot, predict, counters, &loop->line);
}

// Tick `tick`: released at t0 + tick period, its deadline the next release.
// Its latency runs from its release to its line written (the frame's
// delivery on the flight clock, the work on the real clock); above the
// period it is an overrun.
TickEnd run_tick(Loop* loop, std::uint64_t tick) {
  const std::int64_t release = loop->t0 + static_cast<std::int64_t>(tick) * loop->period_ns;
  rbd_flight::clock_wait_until(&loop->clock, release);
  const int slot = 1 - loop->track.previous_slot;
  const FrameStatus frame = rbd_flight::camera_next_frame(loop->camera, &loop->clock, release + loop->period_ns,
                                                          g_frames[slot], frame_bytes());
  if (frame == FrameStatus::kEnd) {
    return TickEnd::kEndOfRecording;
  }
  const std::int64_t delivered = rbd_flight::clock_now_ns(loop->clock);
  const std::int64_t work_start = rbd_flight::monotonic_ns();
  Counters* counters = &loop->counters;
  line_clear(&loop->line);
  const rbd::Status st = run_estimator(frame, tick, slot, loop, counters);
  if (loop->line.overflowed) {
    return TickEnd::kLineOverflow;
  }
  if (loop->line.used > 0) {
    std::fwrite(loop->line.text, 1, loop->line.used, stdout);
    ++counters->lines;
    counters->runtime_errors += st != rbd::Status::kOk;
  }
  const std::int64_t latency = (delivered - release) + (rbd_flight::monotonic_ns() - work_start);
  rbd_flight::histogram_add(&g_latency, latency);
  counters->overruns += latency > loop->period_ns;
  ++counters->ticks;
  if (tick == 0 && loop->options->summary) {
    counters->memory_after_first_tick = rbd_flight::read_resident_memory();
  }
  return TickEnd::kNext;
}

// The fixed-rate loop until the recording ends or --ticks have run.
int run_loop(const Options& o, rbd_flight::Camera* camera) {
  Loop loop{&o, camera, rbd_flight::clock_start(!o.wait), static_cast<std::int64_t>(1e9 / o.rate_hz), 0,
            rbd_flight::JsonLine{g_line_text, sizeof g_line_text, 0, false}, Track{}, Counters{}};
  const std::int64_t wall_start = rbd_flight::monotonic_ns();
  loop.t0 = rbd_flight::clock_now_ns(loop.clock);
  TickEnd end = TickEnd::kNext;
  for (std::uint64_t tick = 0; end == TickEnd::kNext && (o.max_ticks == 0 || tick < o.max_ticks); ++tick) {
    end = run_tick(&loop, tick);
  }
  if (end == TickEnd::kLineOverflow) {
    return fail("output line overflow", "");
  }
  std::fflush(stdout);
  if (o.summary) {
    print_summary(loop.counters, o.estimator == Estimator::kFilter, loop.period_ns,
                  rbd_flight::monotonic_ns() - wall_start);
  }
  if (std::ferror(stdout)) {
    return fail("cannot write the output", "");
  }
  if (!loop.track.any_good_frame) {
    return fail("no frame could be read in", o.frame_dir);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  const int parsed = parse_options(argc, argv, &options);
  if (parsed != 0) {
    return parsed < 0 ? 0 : parsed;
  }
  std::setvbuf(stdout, g_stdout_buffer, _IOLBF, sizeof g_stdout_buffer);
  std::memset(g_arena, 0, sizeof g_arena);  // resident before the predictor uses it
  const int loaded = load_model(options.model_path);
  if (loaded != 0) {
    return loaded;
  }
  if (frame_bytes() > kMaxFrameBytes) {
    return fail("the model's images are larger than the static frame buffers", "");
  }
  rbd_flight::Camera camera{};
  const rbd_flight::CameraConfig config{options.frame_dir, options.max_missing, options.loop_recording};
  if (!rbd_flight::camera_open(&camera, config)) {
    return fail("cannot open the frame directory", options.frame_dir);
  }
  if (options.estimator == Estimator::kFilter) {
    const int started = start_tracker();
    if (started != 0) {
      return started;
    }
  }
  prefault_memory(options.predict, options.estimator);
  return run_loop(options, &camera);
}
