/* rbd flight runtime: C interface over the C++ API (rbd/model.h,
 * rbd/predictor.h), for C firmware. No heap; every call returns a status
 * (0 = ok, otherwise the value of rbd::Status; rbd_status_name() names it).
 *
 *   static rbd_model model;  static rbd_predictor predictor;
 *   static uint8_t arena[32768] __attribute__((aligned(4)));
 *   if (rbd_model_load(&model, model_bytes, model_size) != 0) ...;
 *   if (rbd_predictor_init(&predictor, &model, arena, sizeof arena) != 0) ...;
 *   rbd_estimate e;  rbd_estimate_state(&predictor, frame0, frame1, image_bytes, &e);
 *   rbd_state start = {{e.q[0], e.q[1], e.q[2], e.q[3]}, {e.pi[0], e.pi[1], e.pi[2]}};
 *   rbd_state future[30];  rbd_rollout(&predictor, &start, 30, future, 30);
 */
#ifndef RBD_RBD_H
#define RBD_RBD_H

#include <stddef.h>  // NOLINT(hicpp-deprecated-headers): a C header, compiled as C by firmware
#include <stdint.h>  // NOLINT(hicpp-deprecated-headers): a C header, compiled as C by firmware

#ifdef __cplusplus
extern "C" {
#endif

typedef int32_t rbd_status;

/* Storage for a loaded model and a predictor; treat as opaque. */
typedef struct {
  uint64_t opaque[48];
} rbd_model;
typedef struct {
  uint64_t opaque[8];
} rbd_predictor;

/* Attitude quaternion [w, x, y, z] (body -> inertial) and body angular momentum. */
typedef struct {
  float q[4];
  float pi[3];
} rbd_state;

typedef struct {
  float R[9];     /* inertial_R_body, row-major */
  float q[4];     /* [w, x, y, z] (w >= 0 from rbd_estimate_state) */
  float omega[3]; /* body angular velocity, rad/s */
  float pi[3];    /* body angular momentum J omega */
} rbd_estimate;

/* `bytes` must be 4-byte aligned and outlive the model. */
rbd_status rbd_model_load(rbd_model* model, const uint8_t* bytes, size_t size);
size_t rbd_required_arena_bytes(const rbd_model* model);
rbd_status rbd_predictor_init(rbd_predictor* predictor, const rbd_model* model, void* arena, size_t arena_bytes);
rbd_status rbd_estimate_state(rbd_predictor* predictor, const uint8_t* frame_t, const uint8_t* frame_t1,
                              size_t image_bytes, rbd_estimate* estimate);
/* The encoder alone: one image -> inertial_R_body, row-major. */
rbd_status rbd_encode(rbd_predictor* predictor, const uint8_t* image, size_t image_bytes, float R[9]);
/* Most frames rbd_estimate_state_fitted takes (its copy of them lives on the
 * stack: 36 bytes a frame). */
#define RBD_C_MAX_FIT_FRAMES 64u /* NOLINT(cppcoreguidelines-macro-usage): a C header, C has no constexpr */
/* The state fitted to n_frames (3 .. RBD_C_MAX_FIT_FRAMES) encoded attitudes
 * of consecutive frames, oldest first, 9 row-major floats each (rbd_encode's),
 * at the last of them (Predictor::estimate_state_fitted, rbd/state_fit.h). */
rbd_status rbd_estimate_state_fitted(const rbd_predictor* predictor, const float* R, uint32_t n_frames,
                                     rbd_estimate* estimate);
rbd_status rbd_rollout(const rbd_predictor* predictor, const rbd_state* initial, uint32_t n_steps, rbd_state* out,
                       uint32_t capacity);
rbd_status rbd_decode(rbd_predictor* predictor, const float R[9], uint8_t* image, size_t image_bytes);

/* Tracking frame by frame (rbd/attitude_tracker.h: the attitude filter,
 * acquired by the batch state fit; Predictor::filter_*). The caller owns the
 * tracker's storage (about 1.5 KB; static on bare metal). */
typedef struct {
  uint64_t opaque[192];
} rbd_tracker;
typedef struct {
  float measurement_sigma;  /* the encoder's attitude error per axis, 1 sigma (rad) */
  float process_attitude;   /* attitude random walk density (rad^2 / s) */
  float process_momentum;   /* momentum random walk density (Pi units^2 / s) */
  float gate;               /* Mahalanobis distance^2 above which a frame is gated out (3 d.o.f.) */
  uint32_t acquire_frames;  /* frames of the first batch fit, 3 .. 32 */
  uint32_t reacquire_after; /* frames gated out in a row before the fit again, >= 1 */
} rbd_tracker_config;
/* The runtime's defaults (rbd::default_tracker_config). */
rbd_tracker_config rbd_tracker_default_config(void);
/* The defaults with the model file's calibrated attitude noise, where it has
 * one (Predictor::tracker_config); the defaults for a null predictor. */
rbd_tracker_config rbd_tracker_model_config(const rbd_predictor* predictor);
rbd_status rbd_filter_init(const rbd_predictor* predictor, const rbd_tracker_config* config, rbd_tracker* tracker);
/* Encodes the frame and fuses it; *accepted (may be null) says whether the
 * filter took it (0 before acquisition and for a frame gated out). */
rbd_status rbd_filter_update(rbd_predictor* predictor, const rbd_tracker_config* config, rbd_tracker* tracker,
                             const uint8_t* frame, size_t image_bytes, int* accepted);
/* A missing frame. */
rbd_status rbd_filter_skip(const rbd_predictor* predictor, const rbd_tracker_config* config, rbd_tracker* tracker);
/* The estimate at the last frame (not_initialised until acquired). */
rbd_status rbd_filter_state(const rbd_predictor* predictor, const rbd_tracker* tracker, rbd_estimate* estimate);
/* rbd_rollout from that estimate. */
rbd_status rbd_filter_predict(const rbd_predictor* predictor, const rbd_tracker* tracker, uint32_t n_steps,
                              rbd_state* out, uint32_t capacity);
const char* rbd_status_name(rbd_status status);

#ifdef __cplusplus
}
#endif

#endif /* RBD_RBD_H */
