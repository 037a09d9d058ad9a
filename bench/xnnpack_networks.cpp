#include "xnnpack_networks.h"

#include <xnnpack.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include "rbd/detmath.h"
#include "rbd/so3.h"
#include "rbd_model_generated.h"

namespace rbd::bench::xnn {

struct Shape {
  std::uint32_t c = 0, h = 0, w = 0;
  std::uint32_t size() const { return c * h * w; }
};
struct Quant {
  float scale = 1.0f;
  std::int32_t zp = 0;
};

// One layer: its operator(s), reading buffer `in` and writing buffer `out`.
struct Step {
  std::string name, op;
  std::vector<xnn_operator_t> ops;
  std::size_t in = 0, out = 0;
  Shape out_shape;
  bool float_out = false;
  bool copies = false;  // up-sampling by copy operators
};

class Network {
 public:
  ~Network() {
    for (Step& s : steps)
      for (xnn_operator_t o : s.ops) xnn_delete_operator(o);
  }
  std::vector<std::vector<float>> bufs;  // float storage: 4-byte aligned for every element type
  std::vector<Step> steps;
  std::vector<float> constants;          // the latent's per-output scale (multiply's second input)
  bool float_model = false;

  std::size_t add_buffer(std::size_t bytes) {
    bufs.emplace_back(bytes / 4 + 32, 0.0f);  // + 128 bytes: XNNPACK may read a little past the end
    return bufs.size() - 1;
  }
};

namespace {

float inf() { return std::numeric_limits<float>::infinity(); }

bool check(xnn_status s, const std::string& what, std::string* why) {
  if (s == xnn_status_success) return true;
  *why = what + ": XNNPACK status " + std::to_string(static_cast<int>(s));
  return false;
}

// The real factor of our requantisation, M 2^-shift (= s_in s_w / s_out).
double requant_factor(std::int32_t m, std::uint8_t shift) { return std::ldexp(static_cast<double>(m), -shift); }

// OIHW -> OHWI.
template <typename T>
std::vector<T> ohwi(const T* w, std::uint32_t o, std::uint32_t i, std::uint32_t kh, std::uint32_t kw) {
  std::vector<T> r(static_cast<std::size_t>(o) * i * kh * kw);
  for (std::uint32_t a = 0; a < o; ++a)
    for (std::uint32_t c = 0; c < i; ++c)
      for (std::uint32_t y = 0; y < kh; ++y)
        for (std::uint32_t x = 0; x < kw; ++x)
          r[((static_cast<std::size_t>(a) * kh + y) * kw + x) * i + c] = w[((static_cast<std::size_t>(a) * i + c) * kh + y) * kw + x];
  return r;
}

// A dense layer [out][in] reading `in` (CHW-flattened) and writing `out`
// (CHW view): its rows and columns in NHWC order. row_of[r'] = r.
std::vector<std::uint32_t> nhwc_order(const Shape& s) {
  std::vector<std::uint32_t> order(s.size());
  for (std::uint32_t c = 0; c < s.c; ++c)
    for (std::uint32_t y = 0; y < s.h; ++y)
      for (std::uint32_t x = 0; x < s.w; ++x) order[(y * s.w + x) * s.c + c] = (c * s.h + y) * s.w + x;
  return order;
}
template <typename T>
std::vector<T> permute_dense(const T* w, const Shape& in, const Shape& out) {
  const std::vector<std::uint32_t> col = nhwc_order(in), row = nhwc_order(out);
  const std::size_t n_in = in.size(), n_out = out.size();
  std::vector<T> r(n_in * n_out);
  for (std::size_t o = 0; o < n_out; ++o)
    for (std::size_t i = 0; i < n_in; ++i) r[o * n_in + i] = w[row[o] * n_in + col[i]];
  return r;
}
template <typename T>
std::vector<T> permute_rows(const T* v, const Shape& out) {
  const std::vector<std::uint32_t> row = nhwc_order(out);
  std::vector<T> r(row.size());
  for (std::size_t o = 0; o < row.size(); ++o) r[o] = v[row[o]];
  return r;
}

const schema::Network* schema_network(const rbd::Model& m, rbd::NetworkId id) {
  const auto* root = static_cast<const schema::Model*>(m.root);
  return id == rbd::NetworkId::kEncoder ? root->encoder() : root->decoder();
}

// Per-channel kernel scales that make XNNPACK's requantisation factor
// s_in k[c] / s_out equal ours, M[c] 2^-shift[c].
std::vector<float> kernel_scales(const flatbuffers::Vector<std::int32_t>* m, const flatbuffers::Vector<std::uint8_t>* sh,
                                 const Quant& qi, const Quant& qo) {
  std::vector<float> k(m->size());
  for (flatbuffers::uoffset_t c = 0; c < m->size(); ++c) {
    k[c] = static_cast<float>(requant_factor(m->Get(c), sh->Get(c)) * qo.scale / qi.scale);
  }
  return k;
}

bool build_f32(const schema::Layer* L, const Shape& in, const Shape& out, Step& st, std::string* why) {
  xnn_operator_t op = nullptr;
  const std::string what = L->name() ? L->name()->str() : std::string("layer");
  switch (L->params_type()) {
    case schema::LayerParams::Conv2d: {
      const schema::Conv2d* p = L->params_as_Conv2d();
      const std::uint32_t k = p->kernel(), pad = p->padding();
      const std::vector<float> w = ohwi(p->weights_f32()->data(), out.c, in.c, k, k);
      st.op = "convolution2d_nhwc_f32";
      if (!check(xnn_create_convolution2d_nhwc_f32(pad, pad, pad, pad, k, k, p->stride(), p->stride(), 1, 1, 1, in.c,
                                                   out.c, in.c, out.c, w.data(), p->bias_f32()->data(), -inf(), inf(),
                                                   0, &op),
                 what, why))
        return false;
      break;
    }
    case schema::LayerParams::Dense: {
      const schema::Dense* p = L->params_as_Dense();
      const std::vector<float> w = permute_dense(p->weights_f32()->data(), in, out);
      const std::vector<float> b = permute_rows(p->bias_f32()->data(), out);
      st.op = "fully_connected_nc_f32";
      if (!check(xnn_create_fully_connected_nc_f32(in.size(), out.size(), in.size(), out.size(), w.data(), b.data(),
                                                   -inf(), inf(), 0, &op),
                 what, why))
        return false;
      break;
    }
    case schema::LayerParams::MaxPool2d: {
      const schema::MaxPool2d* p = L->params_as_MaxPool2d();
      st.op = "max_pooling2d_nhwc_f32";
      if (!check(xnn_create_max_pooling2d_nhwc_f32(0, 0, 0, 0, p->size(), p->size(), p->stride(), p->stride(), 1, 1,
                                                   in.c, in.c, in.c, -inf(), inf(), 0, &op),
                 what, why))
        return false;
      break;
    }
    case schema::LayerParams::Upsample: {
      const std::uint32_t f = L->params_as_Upsample()->factor();
      const std::vector<float> ones(static_cast<std::size_t>(in.c) * f * f, 1.0f), zeros(in.c, 0.0f);
      st.op = "deconvolution2d_nhwc_f32 (depthwise, weights 1)";
      if (!check(xnn_create_deconvolution2d_nhwc_f32(0, 0, 0, 0, f, f, f, f, 1, 1, in.c, 1, 1, in.c, in.c,
                                                     ones.data(), zeros.data(), -inf(), inf(), 0, &op),
                 what, why))
        return false;
      break;
    }
    case schema::LayerParams::Activation: {
      const schema::Activation* p = L->params_as_Activation();
      const std::size_t n = out.size();
      switch (p->kind()) {
        case schema::ActivationKind::Elu:
          st.op = "elu_nc_f32";
          if (!check(xnn_create_elu_nc_f32(n, n, n, p->alpha(), 0, &op), what, why)) return false;
          break;
        case schema::ActivationKind::Relu:
          st.op = "clamp_nc_f32";
          if (!check(xnn_create_clamp_nc_f32(n, n, n, 0.0f, inf(), 0, &op), what, why)) return false;
          break;
        case schema::ActivationKind::Sigmoid:
          st.op = "sigmoid_nc_f32";
          if (!check(xnn_create_sigmoid_nc_f32(n, n, n, 0, &op), what, why)) return false;
          break;
        default:
          st.op = "copy_nc_x32";
          if (!check(xnn_create_copy_nc_x32(n, n, n, 0, &op), what, why)) return false;
          break;
      }
      break;
    }
    case schema::LayerParams::ChannelAffine: {
      const schema::ChannelAffine* p = L->params_as_ChannelAffine();
      st.op = "convolution2d_nhwc_f32 (depthwise 1x1)";
      if (!check(xnn_create_convolution2d_nhwc_f32(0, 0, 0, 0, 1, 1, 1, 1, 1, 1, in.c, 1, 1, in.c, in.c,
                                                   p->scale_f32()->data(), p->offset_f32()->data(), -inf(), inf(), 0,
                                                   &op),
                 what, why))
        return false;
      break;
    }
    default:
      *why = what + ": layer kind without an XNNPACK mapping";
      return false;
  }
  st.ops.push_back(op);
  return true;
}

bool build_i8(const schema::Layer* L, const Shape& in, const Shape& out, const Quant& qi, const Quant& qo, Step& st,
              Network& net, std::string* why) {
  xnn_operator_t op = nullptr;
  const std::string what = L->name() ? L->name()->str() : std::string("layer");
  const auto zi = static_cast<std::int8_t>(qi.zp);
  const auto zo = static_cast<std::int8_t>(qo.zp);
  switch (L->params_type()) {
    case schema::LayerParams::Conv2d: {
      const schema::Conv2d* p = L->params_as_Conv2d();
      const std::uint32_t k = p->kernel(), pad = p->padding();
      const std::vector<std::int8_t> w = ohwi(p->weights_i8()->data(), out.c, in.c, k, k);
      const std::vector<float> ks = kernel_scales(p->multiplier(), p->shift(), qi, qo);
      st.op = "convolution2d_nhwc_qc8";
      if (!check(xnn_create_convolution2d_nhwc_qc8(pad, pad, pad, pad, k, k, p->stride(), p->stride(), 1, 1, 1, in.c,
                                                   out.c, in.c, out.c, zi, qi.scale, ks.data(), w.data(),
                                                   p->bias_i32()->data(), zo, qo.scale, -128, 127, 0, &op),
                 what, why))
        return false;
      break;
    }
    case schema::LayerParams::Dense: {
      const schema::Dense* p = L->params_as_Dense();
      if (p->dequantize_scale() != nullptr) {
        // float(acc) * scale: q - zp_in as exact floats (convert, scale 1),
        // the integer weights and bias as floats, a float fully-connected
        // (every partial sum an integer below 2^24: exact in any order), then
        // the per-output scale (multiply): our value bit for bit.
        const std::vector<std::int8_t> wi = permute_dense(p->weights_i8()->data(), in, out);
        const std::vector<float> w(wi.begin(), wi.end());
        std::vector<float> b(out.size());
        const std::vector<std::int32_t> bi = permute_rows(p->bias_i32()->data(), out);
        double bound = 0;
        for (std::size_t o = 0; o < b.size(); ++o) {
          b[o] = static_cast<float>(bi[o]);
          bound = std::fmax(bound, std::fabs(static_cast<double>(bi[o])) + 127.0 * 255.0 * in.size());
        }
        if (bound >= 16777216.0) {
          *why = what + ": accumulator may exceed 2^24, the float path would not be exact";
          return false;
        }
        net.constants = permute_rows(p->dequantize_scale()->data(), out);
        xnn_operator_t conv = nullptr, fc = nullptr, mul = nullptr;
        if (!check(xnn_create_convert_nc_qs8_f32(in.size(), in.size(), in.size(), 1.0f, zi, 0, &conv), what, why))
          return false;
        st.ops.push_back(conv);
        if (!check(xnn_create_fully_connected_nc_f32(in.size(), out.size(), in.size(), out.size(), w.data(), b.data(),
                                                     -inf(), inf(), 0, &fc),
                   what, why))
          return false;
        st.ops.push_back(fc);
        if (!check(xnn_create_multiply_nd_f32(-inf(), inf(), 0, &mul), what, why)) return false;
        st.ops.push_back(mul);
        st.op = "convert_nc_qs8_f32 + fully_connected_nc_f32 + multiply_nd_f32";
        st.float_out = true;
        return true;
      }
      // A dense layer as a convolution whose kernel covers the input
      // (per-channel weights; this XNNPACK's fully-connected qs8 is per-tensor).
      const std::vector<std::int8_t> w = permute_dense(p->weights_i8()->data(), in, out);
      const std::vector<std::int32_t> b = permute_rows(p->bias_i32()->data(), out);
      const std::vector<float> ks = permute_rows(kernel_scales(p->multiplier(), p->shift(), qi, qo).data(), out);
      st.op = "convolution2d_nhwc_qc8 (kernel = input)";
      if (!check(xnn_create_convolution2d_nhwc_qc8(0, 0, 0, 0, in.h, in.w, 1, 1, 1, 1, 1, in.c, out.size(), in.c,
                                                   out.size(), zi, qi.scale, ks.data(), w.data(), b.data(), zo,
                                                   qo.scale, -128, 127, 0, &op),
                 what, why))
        return false;
      break;
    }
    case schema::LayerParams::MaxPool2d: {
      const schema::MaxPool2d* p = L->params_as_MaxPool2d();
      st.op = "max_pooling2d_nhwc_s8";
      if (!check(xnn_create_max_pooling2d_nhwc_s8(0, 0, 0, 0, p->size(), p->size(), p->stride(), p->stride(), 1, 1,
                                                  in.c, in.c, in.c, -128, 127, 0, &op),
                 what, why))
        return false;
      break;
    }
    case schema::LayerParams::Upsample: {
      const std::uint32_t f = L->params_as_Upsample()->factor();
      const std::vector<std::int8_t> ones(static_cast<std::size_t>(in.c) * f * f, 1);
      const std::vector<std::int32_t> zeros(in.c, 0);
      st.op = "deconvolution2d_nhwc_qs8 (depthwise, weights 1)";
      if (!check(xnn_create_deconvolution2d_nhwc_qs8(0, 0, 0, 0, f, f, f, f, 1, 1, in.c, 1, 1, in.c, in.c, zi,
                                                     qi.scale, 1.0f, ones.data(), zeros.data(), zi, qi.scale, -128,
                                                     127, 0, &op),
                 what, why))
        return false;
      break;
    }
    case schema::LayerParams::Activation: {
      const schema::Activation* p = L->params_as_Activation();
      const std::size_t n = out.size();
      if (p->kind() == schema::ActivationKind::Elu) {
        st.op = "elu_nc_qs8";
        if (!check(xnn_create_elu_nc_qs8(n, n, n, p->alpha(), zi, qi.scale, zo, qo.scale, -128, 127, 0, &op), what,
                   why))
          return false;
      } else if (p->kind() == schema::ActivationKind::Sigmoid) {
        st.op = "sigmoid_nc_qs8";
        if (!check(xnn_create_sigmoid_nc_qs8(n, n, n, zi, qi.scale, zo, qo.scale, -128, 127, 0, &op), what, why))
          return false;
      } else {
        *why = what + ": int8 ReLU / identity tables have no XNNPACK operator here";
        return false;
      }
      break;
    }
    case schema::LayerParams::ChannelAffine: {
      const schema::ChannelAffine* p = L->params_as_ChannelAffine();
      const std::vector<float> ks = kernel_scales(p->multiplier(), p->shift(), qi, qo);
      st.op = "convolution2d_nhwc_qc8 (depthwise 1x1)";
      if (!check(xnn_create_convolution2d_nhwc_qc8(0, 0, 0, 0, 1, 1, 1, 1, 1, 1, in.c, 1, 1, in.c, in.c, zi, qi.scale,
                                                   ks.data(), p->weights_i8()->data(), p->bias_i32()->data(), zo,
                                                   qo.scale, -128, 127, 0, &op),
                 what, why))
        return false;
      break;
    }
    default:
      *why = what + ": layer kind without an XNNPACK mapping";
      return false;
  }
  st.ops.push_back(op);
  return true;
}

// Binds every operator to its buffers (XNNPACK's setup), once.
bool setup(Network& net, const std::vector<Shape>& in_shapes, const schema::Network* sn, std::string* why) {
  for (std::size_t i = 0; i < net.steps.size(); ++i) {
    Step& st = net.steps[i];
    const Shape& in = in_shapes[i];
    void* src = net.bufs[st.in].data();
    void* dst = net.bufs[st.out].data();
    const schema::Layer* L = sn->layers()->Get(static_cast<flatbuffers::uoffset_t>(i));
    const std::string what = st.name + " (setup)";
    xnn_status s = xnn_status_success;
    const bool f = net.float_model;
    auto* fs = static_cast<const float*>(src);
    auto* fd = static_cast<float*>(dst);
    auto* is = static_cast<const std::int8_t*>(src);
    auto* id = static_cast<std::int8_t*>(dst);
    switch (L->params_type()) {
      case schema::LayerParams::Conv2d:
      case schema::LayerParams::ChannelAffine:
        s = f ? xnn_setup_convolution2d_nhwc_f32(st.ops[0], 1, in.h, in.w, fs, fd, nullptr)
              : xnn_setup_convolution2d_nhwc_qc8(st.ops[0], 1, in.h, in.w, is, id, nullptr);
        break;
      case schema::LayerParams::Dense:
        if (f) {
          s = xnn_setup_fully_connected_nc_f32(st.ops[0], 1, fs, fd, nullptr);
        } else if (st.float_out) {
          // convert into a scratch buffer, fc into a second, multiply into dst.
          const std::size_t a = net.add_buffer(in.size() * 4), b = net.add_buffer(st.out_shape.size() * 4);
          float* fa = net.bufs[a].data();
          float* fb = net.bufs[b].data();
          fd = static_cast<float*>(static_cast<void*>(net.bufs[st.out].data()));
          s = xnn_setup_convert_nc_qs8_f32(st.ops[0], 1, static_cast<const std::int8_t*>(static_cast<const void*>(net.bufs[st.in].data())), fa, nullptr);
          if (s == xnn_status_success) s = xnn_setup_fully_connected_nc_f32(st.ops[1], 1, fa, fb, nullptr);
          const std::size_t shape[1] = {st.out_shape.size()};
          if (s == xnn_status_success)
            s = xnn_setup_multiply_nd_f32(st.ops[2], 1, shape, 1, shape, fb, net.constants.data(), fd, nullptr);
        } else {
          s = xnn_setup_convolution2d_nhwc_qc8(st.ops[0], 1, in.h, in.w, is, id, nullptr);
        }
        break;
      case schema::LayerParams::MaxPool2d:
        s = f ? xnn_setup_max_pooling2d_nhwc_f32(st.ops[0], 1, in.h, in.w, fs, fd, nullptr)
              : xnn_setup_max_pooling2d_nhwc_s8(st.ops[0], 1, in.h, in.w, is, id, nullptr);
        break;
      case schema::LayerParams::Upsample:
        if (st.copies) {
          const std::uint32_t uf = L->params_as_Upsample()->factor();
          const std::size_t e = f ? 4 : 1;
          const std::size_t mid = net.add_buffer(static_cast<std::size_t>(in.h) * in.w * uf * in.c * e);
          auto* m = static_cast<std::uint8_t*>(static_cast<void*>(net.bufs[mid].data()));
          auto* d = static_cast<std::uint8_t*>(static_cast<void*>(net.bufs[st.out].data()));
          const auto* sp = static_cast<const std::uint8_t*>(static_cast<const void*>(net.bufs[st.in].data()));
          for (std::uint32_t k = 0; k < 2 * uf && s == xnn_status_success; ++k) {
            const bool rows = k >= uf;
            const std::uint32_t j = rows ? k - uf : k;
            const std::size_t batch = rows ? in.h : static_cast<std::size_t>(in.h) * in.w;
            const std::uint8_t* from = rows ? m : sp;
            std::uint8_t* to = rows ? d + static_cast<std::size_t>(j) * uf * in.w * in.c * e : m + static_cast<std::size_t>(j) * in.c * e;
            s = f ? xnn_setup_copy_nc_x32(st.ops[k], batch, from, to, nullptr)
                  : xnn_setup_copy_nc_x8(st.ops[k], batch, from, to, nullptr);
          }
          break;
        }
        s = f ? xnn_setup_deconvolution2d_nhwc_f32(st.ops[0], 1, in.h, in.w, 0, 0, fs, fd, nullptr)
              : xnn_setup_deconvolution2d_nhwc_qs8(st.ops[0], 1, in.h, in.w, 0, 0, is, id, nullptr);
        break;
      case schema::LayerParams::Activation: {
        const schema::ActivationKind k = L->params_as_Activation()->kind();
        if (k == schema::ActivationKind::Elu) {
          s = f ? xnn_setup_elu_nc_f32(st.ops[0], 1, fs, fd, nullptr) : xnn_setup_elu_nc_qs8(st.ops[0], 1, is, id, nullptr);
        } else if (k == schema::ActivationKind::Sigmoid) {
          s = f ? xnn_setup_sigmoid_nc_f32(st.ops[0], 1, fs, fd, nullptr)
                : xnn_setup_sigmoid_nc_qs8(st.ops[0], 1, is, id, nullptr);
        } else if (k == schema::ActivationKind::Relu) {
          s = xnn_setup_clamp_nc_f32(st.ops[0], 1, fs, fd, nullptr);
        } else {
          s = xnn_setup_copy_nc_x32(st.ops[0], 1, fs, fd, nullptr);
        }
        break;
      }
      default:
        break;
    }
    if (!check(s, what, why)) return false;
  }
  return true;
}

}  // namespace

bool initialize(std::string* why) {
  static const xnn_status s = xnn_initialize(nullptr);
  if (s == xnn_status_success) return true;
  if (why) *why = "xnn_initialize failed: status " + std::to_string(static_cast<int>(s));
  return false;
}

XnnNetwork::~XnnNetwork() = default;

// Nearest-neighbour up-sampling by f as 2f strided copies (NHWC): the
// columns into a scratch tensor H x fW (copy k writes every f-th pixel from
// k), then its rows into the output fH x fW (copy k writes every f-th row
// from k). Pure data movement, like the runtime's own kernel.
bool build_upsample_copies(std::uint32_t f, const Shape& in, std::size_t e, Step& st, std::string* why) {
  st.op = e == 4 ? "2f x copy_nc_x32 (strided)" : "2f x copy_nc_x8 (strided)";
  st.copies = true;
  for (std::uint32_t k = 0; k < 2 * f; ++k) {
    const bool rows = k >= f;
    const std::size_t ch = rows ? static_cast<std::size_t>(f) * in.w * in.c : in.c;
    const std::size_t out_stride = ch * f;
    xnn_operator_t op = nullptr;
    const xnn_status s = e == 4 ? xnn_create_copy_nc_x32(ch, ch, out_stride, 0, &op)
                                : xnn_create_copy_nc_x8(ch, ch, out_stride, 0, &op);
    if (!check(s, st.name, why)) return false;
    st.ops.push_back(op);
  }
  return true;
}

std::unique_ptr<XnnNetwork> XnnNetwork::build(const rbd::Model& model, rbd::NetworkId id, std::string* why,
                                              Upsampling upsampling) {
  if (!initialize(why)) return nullptr;
  const schema::Network* sn = schema_network(model, id);
  if (sn == nullptr) {
    *why = "the model has no such network";
    return nullptr;
  }
  auto net = std::make_unique<Network>();
  net->float_model = model.number_type == rbd::NumberType::kFloat32;
  const std::size_t e = net->float_model ? 4 : 1;
  const schema::Shape& s0 = *sn->input_shape();
  Shape in{s0.channels(), s0.height(), s0.width()};
  Quant q;
  if (!net->float_model) q = {sn->input_quant()->scale(), sn->input_quant()->zero_point()};
  std::vector<Shape> in_shapes;
  net->add_buffer(in.size() * e);
  for (flatbuffers::uoffset_t i = 0; i < sn->layers()->size(); ++i) {
    const schema::Layer* L = sn->layers()->Get(i);
    const schema::Shape& so = *L->output_shape();
    const Shape out{so.channels(), so.height(), so.width()};
    Step st;
    st.name = L->name() ? L->name()->str() : std::to_string(i);
    st.out_shape = out;
    st.in = net->bufs.size() - 1;
    bool ok = false;
    Quant qo = q;
    if (L->params_type() == schema::LayerParams::Upsample && upsampling == Upsampling::kCopies) {
      ok = build_upsample_copies(L->params_as_Upsample()->factor(), in, e, st, why);
      st.float_out = net->float_model;
    } else if (net->float_model) {
      ok = build_f32(L, in, out, st, why);
      st.float_out = true;
    } else {
      if (L->output_quant() != nullptr) qo = {L->output_quant()->scale(), L->output_quant()->zero_point()};
      ok = build_i8(L, in, out, q, qo, st, *net, why);
    }
    if (!ok) {
      for (xnn_operator_t o : st.ops) xnn_delete_operator(o);
      return nullptr;
    }
    st.out = net->add_buffer(out.size() * (st.float_out ? 4 : e));
    net->steps.push_back(std::move(st));
    in_shapes.push_back(in);
    in = out;
    q = qo;
  }
  if (!setup(*net, in_shapes, sn, why)) return nullptr;
  std::unique_ptr<XnnNetwork> r(new XnnNetwork());
  r->net_ = std::move(net);
  return r;
}

void* XnnNetwork::input() noexcept { return net_->bufs[0].data(); }
const void* XnnNetwork::output() const noexcept { return net_->bufs[net_->steps.back().out].data(); }
std::size_t XnnNetwork::layers() const noexcept { return net_->steps.size(); }
void* XnnNetwork::layer_input(std::size_t i) noexcept { return net_->bufs[net_->steps[i].in].data(); }
const void* XnnNetwork::layer_output(std::size_t i) const noexcept { return net_->bufs[net_->steps[i].out].data(); }
const char* XnnNetwork::layer_op(std::size_t i) const noexcept { return net_->steps[i].op.c_str(); }

bool XnnNetwork::run_layer(std::size_t i) noexcept {
  for (xnn_operator_t o : net_->steps[i].ops)
    if (xnn_run_operator(o, nullptr) != xnn_status_success) return false;
  return true;
}

bool XnnNetwork::run() noexcept {
  for (const Step& st : net_->steps)
    for (xnn_operator_t o : st.ops)
      if (xnn_run_operator(o, nullptr) != xnn_status_success) return false;
  return true;
}

// ---------------------------------------------------------------------------
namespace {

std::uint8_t to_pixel(float v) {
  const std::int32_t p = rbd::detmath::round_to_int(255.0f * v);
  return static_cast<std::uint8_t>(p < 0 ? 0 : (p > 255 ? 255 : p));
}

std::int8_t quantize(float x, float scale, std::int32_t zp) {
  const std::int64_t v = static_cast<std::int64_t>(rbd::detmath::round_to_int(x / scale)) + zp;
  return static_cast<std::int8_t>(v < -128 ? -128 : (v > 127 ? 127 : v));
}

const schema::Model* root_of(const rbd::Model& m) { return static_cast<const schema::Model*>(m.root); }

}  // namespace

XnnModel::XnnModel(const rbd::Model& m, Upsampling upsampling) : model(&m) {
  encoder = XnnNetwork::build(m, rbd::NetworkId::kEncoder, &error, upsampling);
  if (encoder == nullptr) {
    error = "encoder: " + error;
    return;
  }
  if (m.has_decoder) {
    decoder = XnnNetwork::build(m, rbd::NetworkId::kDecoder, &error, upsampling);
    if (decoder == nullptr) error = "decoder: " + error;
  }
}

bool XnnModel::encode(const std::uint8_t* image, rbd::Mat3* R, float latent[6]) noexcept {
  const std::size_t n = static_cast<std::size_t>(model->image_height) * model->image_width * model->image_channels;
  const schema::Model* root = root_of(*model);
  if (model->number_type == rbd::NumberType::kFloat32) {
    // NHWC is the camera's layout: no transposition.
    float* x = static_cast<float*>(encoder->input());
    const float ps = root->image()->pixel_scale(), po = root->image()->pixel_offset();
    for (std::size_t i = 0; i < n; ++i) x[i] = static_cast<float>(image[i]) * ps + po;
  } else {
    auto* x = static_cast<std::int8_t*>(encoder->input());
    for (std::size_t i = 0; i < n; ++i) x[i] = static_cast<std::int8_t>(static_cast<std::int32_t>(image[i]) - 128);
  }
  if (!encoder->run()) return false;
  float z[6];
  if (model->number_type == rbd::NumberType::kFloat32 || model->encoder.float_output) {
    std::memcpy(z, encoder->output(), sizeof z);
  } else {
    const auto* layers = root->encoder()->layers();
    const schema::Quant* q = layers->Get(layers->size() - 1u)->output_quant();
    const auto* y = static_cast<const std::int8_t*>(encoder->output());
    for (int i = 0; i < 6; ++i) z[i] = q->scale() * static_cast<float>(static_cast<std::int32_t>(y[i]) - q->zero_point());
  }
  if (latent != nullptr) std::memcpy(latent, z, sizeof z);
  return rbd::s2s2_to_rotation(z, R) == rbd::Status::kOk;
}

bool XnnModel::decode(const rbd::Mat3& R, std::uint8_t* image) noexcept {
  const float z[6] = {R.m[0][0], R.m[1][0], R.m[2][0], R.m[0][1], R.m[1][1], R.m[2][1]};
  const schema::Model* root = root_of(*model);
  const std::size_t n = static_cast<std::size_t>(model->image_height) * model->image_width * model->image_channels;
  if (model->number_type == rbd::NumberType::kFloat32) {
    std::memcpy(decoder->input(), z, sizeof z);
    if (!decoder->run()) return false;
    const auto* y = static_cast<const float*>(decoder->output());
    for (std::size_t i = 0; i < n; ++i) image[i] = to_pixel(y[i]);
  } else {
    const schema::Quant* qi = root->decoder()->input_quant();
    auto* x = static_cast<std::int8_t*>(decoder->input());
    for (int i = 0; i < 6; ++i) x[i] = quantize(z[i], qi->scale(), qi->zero_point());
    if (!decoder->run()) return false;
    const auto* layers = root->decoder()->layers();
    const schema::Quant* q = layers->Get(layers->size() - 1u)->output_quant();
    const auto* y = static_cast<const std::int8_t*>(decoder->output());
    for (std::size_t i = 0; i < n; ++i)
      image[i] = to_pixel(q->scale() * static_cast<float>(static_cast<std::int32_t>(y[i]) - q->zero_point()));
  }
  return true;
}

bool XnnModel::estimate_state(const std::uint8_t* f0, const std::uint8_t* f1, rbd::EstimatedState* s) noexcept {
  rbd::Mat3 R1{};
  if (!encode(f0, &s->inertial_R_body) || !encode(f1, &R1)) return false;
  if (rbd::body_angular_velocity(s->inertial_R_body, R1, model->integrator.dt, &s->omega_body) != rbd::Status::kOk)
    return false;
  if (rbd::shepperd_quaternion(s->inertial_R_body, &s->inertial_q_body) != rbd::Status::kOk) return false;
  s->pi_body = rbd::body_momentum_from_angular_velocity(s->omega_body, model->inertia.J);
  return rbd::check_step_rotation(s->pi_body, model->inertia.J_inv,
                                  model->integrator.dt / static_cast<float>(model->integrator.substeps)) ==
         rbd::Status::kOk;
}

// ---------------------------------------------------------------------------
namespace {

struct Capture {
  std::vector<std::vector<std::uint8_t>> outputs;  // each layer's output, bytes
  std::size_t element_bytes = 4;
  const schema::Network* net = nullptr;
  bool int8 = false;
};

void observe(void* ctx, std::uint32_t layer, const void* out, std::uint32_t elements) {
  auto* c = static_cast<Capture*>(ctx);
  const schema::Layer* L = c->net->layers()->Get(layer);
  const schema::Dense* d = L->params_as_Dense();
  const std::size_t e = (!c->int8 || (d != nullptr && d->dequantize_scale() != nullptr)) ? 4 : 1;
  const auto* p = static_cast<const std::uint8_t*>(out);
  c->outputs.emplace_back(p, p + elements * e);
}

// CHW <-> HWC of one tensor, e bytes per element.
void chw_to_hwc(const std::uint8_t* src, std::uint8_t* dst, const Shape& s, std::size_t e) {
  for (std::uint32_t c = 0; c < s.c; ++c)
    for (std::uint32_t p = 0; p < s.h * s.w; ++p)
      std::memcpy(dst + (static_cast<std::size_t>(p) * s.c + c) * e, src + (static_cast<std::size_t>(c) * s.h * s.w + p) * e, e);
}

// Compares an XNNPACK HWC output with our CHW output.
void compare(const void* xnn_hwc, const std::vector<std::uint8_t>& ours, const Shape& s, bool int8, LayerAgreement* a) {
  a->elements = s.size();
  a->int8 = int8;
  for (std::uint32_t c = 0; c < s.c; ++c) {
    for (std::uint32_t p = 0; p < s.h * s.w; ++p) {
      const std::size_t hwc = static_cast<std::size_t>(p) * s.c + c, chw = static_cast<std::size_t>(c) * s.h * s.w + p;
      if (int8) {
        const int x = static_cast<const std::int8_t*>(xnn_hwc)[hwc];
        const int o = static_cast<std::int8_t>(ours[chw]);
        a->max_abs_diff = std::fmax(a->max_abs_diff, std::abs(x - o));
        a->differing += x != o ? 1u : 0u;
      } else {
        const float x = static_cast<const float*>(xnn_hwc)[hwc];
        float o;
        std::memcpy(&o, ours.data() + chw * 4, 4);
        a->max_abs_diff = std::fmax(a->max_abs_diff, std::fabs(static_cast<double>(x) - o));
        a->max_abs_ours = std::fmax(a->max_abs_ours, std::fabs(static_cast<double>(o)));
        a->differing += x != o ? 1u : 0u;
      }
    }
  }
  a->rel = a->max_abs_ours > 0 ? a->max_abs_diff / a->max_abs_ours : a->max_abs_diff;
  a->ok = int8 ? a->max_abs_diff <= kInt8Quanta : a->rel <= kFloatRel;
}

// An int8 activation's table as XNNPACK computes it (its own operator
// with the layer's quantisation, fed all 256 inputs) against the file's.
int table_difference(const schema::Network* sn, std::size_t i) {
  const schema::Layer* L = sn->layers()->Get(static_cast<flatbuffers::uoffset_t>(i));
  const schema::Activation* p = L->params_as_Activation();
  const schema::Quant* qi = i == 0 ? sn->input_quant() : sn->layers()->Get(static_cast<flatbuffers::uoffset_t>(i - 1))->output_quant();
  const schema::Quant* qo = L->output_quant();
  if (p == nullptr || qi == nullptr || qo == nullptr || p->table_i8() == nullptr) return -1;
  const auto zi = static_cast<std::int8_t>(qi->zero_point()), zo = static_cast<std::int8_t>(qo->zero_point());
  xnn_operator_t op = nullptr;
  xnn_status s = xnn_status_unsupported_parameter;
  if (p->kind() == schema::ActivationKind::Elu) {
    s = xnn_create_elu_nc_qs8(256, 256, 256, p->alpha(), zi, qi->scale(), zo, qo->scale(), -128, 127, 0, &op);
  } else if (p->kind() == schema::ActivationKind::Sigmoid) {
    s = xnn_create_sigmoid_nc_qs8(256, 256, 256, zi, qi->scale(), zo, qo->scale(), -128, 127, 0, &op);
  }
  if (s != xnn_status_success) return -1;
  std::int8_t x[256 + 64], y[256 + 64];
  for (int q = 0; q < 256; ++q) x[q] = static_cast<std::int8_t>(q - 128);
  s = p->kind() == schema::ActivationKind::Elu ? xnn_setup_elu_nc_qs8(op, 1, x, y, nullptr)
                                               : xnn_setup_sigmoid_nc_qs8(op, 1, x, y, nullptr);
  if (s == xnn_status_success) s = xnn_run_operator(op, nullptr);
  xnn_delete_operator(op);
  if (s != xnn_status_success) return -1;
  int n = 0;
  for (int q = 0; q < 256; ++q) n += y[q] != p->table_i8()->Get(static_cast<flatbuffers::uoffset_t>(q)) ? 1 : 0;
  return n;
}

bool check_network(const rbd::Model& model, rbd::NetworkId id, XnnNetwork& xn, const std::vector<std::uint8_t>& input_chw,
                   NetworkAgreement* out, std::string* why) {
  const schema::Network* sn = schema_network(model, id);
  const rbd::NetworkPlan& plan = id == rbd::NetworkId::kEncoder ? model.encoder : model.decoder;
  const bool int8 = model.number_type == rbd::NumberType::kInt8;
  const std::size_t e = int8 ? 1 : 4;
  std::vector<float> b0(plan.buffer_elements[0] + 64), b1(plan.buffer_elements[1] + 64);
  std::memcpy(b0.data(), input_chw.data(), input_chw.size());
  void* const bufs[2] = {b0.data(), b1.data()};
  const void* result = nullptr;
  Capture cap;
  cap.net = sn;
  cap.int8 = int8;
  if (rbd::run_network(model, id, bufs, &result, observe, &cap) != rbd::Status::kOk) {
    *why = "run_network failed";
    return false;
  }
  out->network = id == rbd::NetworkId::kEncoder ? "encoder" : "decoder";
  out->ok = true;
  const schema::Shape& s0 = *sn->input_shape();
  Shape in{s0.channels(), s0.height(), s0.width()};
  for (std::size_t i = 0; i < xn.layers(); ++i) {
    const schema::Layer* L = sn->layers()->Get(static_cast<flatbuffers::uoffset_t>(i));
    const schema::Shape& so = *L->output_shape();
    const Shape os{so.channels(), so.height(), so.width()};
    const std::uint8_t* our_in = i == 0 ? input_chw.data() : cap.outputs[i - 1].data();
    chw_to_hwc(our_in, static_cast<std::uint8_t*>(xn.layer_input(i)), in, e);
    if (!xn.run_layer(i)) {
      *why = "xnn_run_operator failed";
      return false;
    }
    LayerAgreement a;
    a.name = L->name() ? L->name()->str() : std::to_string(i);
    a.op = xn.layer_op(i);
    const schema::Dense* d = L->params_as_Dense();
    const bool layer_int8 = int8 && !(d != nullptr && d->dequantize_scale() != nullptr);
    compare(xn.layer_output(i), cap.outputs[i], os, layer_int8, &a);
    if (int8 && L->params_type() == schema::LayerParams::Activation) a.table_differing = table_difference(sn, i);
    out->ok = out->ok && a.ok;
    out->layers.push_back(a);
    in = os;
  }
  // The whole chain from the network input.
  const Shape first{s0.channels(), s0.height(), s0.width()};
  chw_to_hwc(input_chw.data(), static_cast<std::uint8_t*>(xn.input()), first, e);
  if (!xn.run()) {
    *why = "xnn_run_operator failed";
    return false;
  }
  LayerAgreement whole;
  compare(xn.output(), cap.outputs.back(), in, out->layers.back().int8, &whole);
  out->chain_max_abs_diff = whole.max_abs_diff;
  out->chain_rel = whole.rel;
  out->chain_differing = whole.differing;
  return true;
}

}  // namespace

namespace {

// The encoder's input (CHW, as Predictor::encode writes it) and the
// decoder's (the columns of the rotation the runtime's encoder gives the
// image, quantised as Predictor::decode does).
bool network_inputs(rbd::Predictor& predictor, const rbd::Model& model, const std::uint8_t* image,
                    std::vector<std::uint8_t>* enc_in, std::vector<std::uint8_t>* dec_in, std::string* why) {
  const schema::Model* root = root_of(model);
  const bool int8 = model.number_type == rbd::NumberType::kInt8;
  const std::uint32_t H = model.image_height, W = model.image_width, C = model.image_channels;
  enc_in->assign(static_cast<std::size_t>(H) * W * C * (int8 ? 1 : 4), 0);
  for (std::uint32_t c = 0; c < C; ++c) {
    for (std::uint32_t p = 0; p < H * W; ++p) {
      if (int8) {
        (*enc_in)[c * H * W + p] =
            static_cast<std::uint8_t>(static_cast<std::int8_t>(static_cast<std::int32_t>(image[p * C + c]) - 128));
      } else {
        const float v = static_cast<float>(image[p * C + c]) * root->image()->pixel_scale() + root->image()->pixel_offset();
        std::memcpy(enc_in->data() + (static_cast<std::size_t>(c) * H * W + p) * 4, &v, 4);
      }
    }
  }
  dec_in->clear();
  if (!model.has_decoder) return true;
  rbd::Mat3 R{};
  if (predictor.encode(image, static_cast<std::size_t>(H) * W * C, &R) != rbd::Status::kOk) {
    *why = "the runtime's encode failed";
    return false;
  }
  const float z[6] = {R.m[0][0], R.m[1][0], R.m[2][0], R.m[0][1], R.m[1][1], R.m[2][1]};
  dec_in->assign(int8 ? 6 : 24, 0);
  if (int8) {
    const schema::Quant* qi = root->decoder()->input_quant();
    for (int i = 0; i < 6; ++i) (*dec_in)[i] = static_cast<std::uint8_t>(quantize(z[i], qi->scale(), qi->zero_point()));
  } else {
    std::memcpy(dec_in->data(), z, 24);
  }
  return true;
}

struct Clock {
  std::vector<std::chrono::steady_clock::time_point> t;
};
void tick(void* ctx, std::uint32_t, const void*, std::uint32_t) {
  static_cast<Clock*>(ctx)->t.push_back(std::chrono::steady_clock::now());
}

double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? -1 : v[v.size() / 2];
}

bool time_network(const rbd::Model& model, rbd::NetworkId id, XnnNetwork& xn, const std::vector<std::uint8_t>& input_chw,
                  int reps, LayerTimes* out, std::string* why) {
  const schema::Network* sn = schema_network(model, id);
  const rbd::NetworkPlan& plan = id == rbd::NetworkId::kEncoder ? model.encoder : model.decoder;
  const std::size_t n = xn.layers();
  std::vector<float> b0(plan.buffer_elements[0] + 64), b1(plan.buffer_elements[1] + 64);
  void* const bufs[2] = {b0.data(), b1.data()};
  std::vector<std::vector<double>> rt(n), xt(n);
  const schema::Shape& s0 = *sn->input_shape();
  const Shape first{s0.channels(), s0.height(), s0.width()};
  std::vector<std::uint8_t> hwc(input_chw.size());
  chw_to_hwc(input_chw.data(), hwc.data(), first, model.number_type == rbd::NumberType::kInt8 ? 1 : 4);
  for (int r = 0; r < reps; ++r) {
    std::memcpy(b0.data(), input_chw.data(), input_chw.size());
    Clock c;
    c.t.reserve(n + 1);
    const void* result = nullptr;
    c.t.push_back(std::chrono::steady_clock::now());
    if (rbd::run_network(model, id, bufs, &result, tick, &c) != rbd::Status::kOk) {
      *why = "run_network failed";
      return false;
    }
    for (std::size_t i = 0; i < n; ++i) rt[i].push_back(std::chrono::duration<double, std::nano>(c.t[i + 1] - c.t[i]).count());
    std::memcpy(xn.input(), hwc.data(), hwc.size());
    auto t0 = std::chrono::steady_clock::now();
    for (std::size_t i = 0; i < n; ++i) {
      if (!xn.run_layer(i)) {
        *why = "xnn_run_operator failed";
        return false;
      }
      const auto t1 = std::chrono::steady_clock::now();
      xt[i].push_back(std::chrono::duration<double, std::nano>(t1 - t0).count());
      t0 = t1;
    }
  }
  out->network = id == rbd::NetworkId::kEncoder ? "encoder" : "decoder";
  for (std::size_t i = 0; i < n; ++i) {
    const schema::Layer* L = sn->layers()->Get(static_cast<flatbuffers::uoffset_t>(i));
    out->names.push_back(L->name() ? L->name()->str() : std::to_string(i));
    out->ops.push_back(xn.layer_op(i));
    out->runtime_ns.push_back(median_of(rt[i]));
    out->xnnpack_ns.push_back(median_of(xt[i]));
  }
  return true;
}

}  // namespace

std::vector<NetworkAgreement> check_agreement(rbd::Predictor& predictor, const rbd::Model& model, XnnModel& xm,
                                              const std::uint8_t* image, std::string* why) {
  std::vector<NetworkAgreement> r;
  if (!xm.error.empty()) {
    *why = xm.error;
    return r;
  }
  std::vector<std::uint8_t> enc_in, dec_in;
  if (!network_inputs(predictor, model, image, &enc_in, &dec_in, why)) return {};
  NetworkAgreement enc;
  if (!check_network(model, rbd::NetworkId::kEncoder, *xm.encoder, enc_in, &enc, why)) return {};
  r.push_back(enc);
  if (xm.decoder != nullptr) {
    NetworkAgreement dec;
    if (!check_network(model, rbd::NetworkId::kDecoder, *xm.decoder, dec_in, &dec, why)) return {};
    r.push_back(dec);
  }
  return r;
}

std::vector<LayerTimes> time_layers(rbd::Predictor& predictor, const rbd::Model& model, XnnModel& xm,
                                    const std::uint8_t* image, int reps, std::string* why) {
  std::vector<LayerTimes> r;
  if (!xm.error.empty()) {
    *why = xm.error;
    return r;
  }
  std::vector<std::uint8_t> enc_in, dec_in;
  if (!network_inputs(predictor, model, image, &enc_in, &dec_in, why)) return {};
  LayerTimes e;
  if (!time_network(model, rbd::NetworkId::kEncoder, *xm.encoder, enc_in, reps, &e, why)) return {};
  r.push_back(e);
  if (xm.decoder != nullptr) {
    LayerTimes d;
    if (!time_network(model, rbd::NetworkId::kDecoder, *xm.decoder, dec_in, reps, &d, why)) return {};
    r.push_back(d);
  }
  return r;
}

std::string format_layer_times(const std::vector<LayerTimes>& t) {
  std::string s;
  char line[512];
  for (const LayerTimes& n : t) {
    std::snprintf(line, sizeof line, "%s: median time per layer, microseconds (ratio runtime / XNNPACK)\n", n.network.c_str());
    s += line;
    double rs = 0, xs = 0;
    for (std::size_t i = 0; i < n.names.size(); ++i) {
      std::snprintf(line, sizeof line, "  %-16s %-58s %9.2f %9.2f %7.2fx\n", n.names[i].c_str(), n.ops[i].c_str(),
                    n.runtime_ns[i] / 1e3, n.xnnpack_ns[i] / 1e3, n.runtime_ns[i] / n.xnnpack_ns[i]);
      s += line;
      rs += n.runtime_ns[i];
      xs += n.xnnpack_ns[i];
    }
    std::snprintf(line, sizeof line, "  %-16s %-58s %9.2f %9.2f %7.2fx\n", "sum", "", rs / 1e3, xs / 1e3, rs / xs);
    s += line;
  }
  return s;
}

std::string format_agreement(const std::vector<NetworkAgreement>& a) {
  std::string s;
  char line[512];
  for (const NetworkAgreement& n : a) {
    std::snprintf(line, sizeof line, "%s: layer by layer on the runtime's own inputs (float: max|diff|/max|ours| <= %.0e; int8: <= %d quantum)\n",
                  n.network.c_str(), kFloatRel, kInt8Quanta);
    s += line;
    for (const LayerAgreement& l : n.layers) {
      if (l.int8) {
        char table[64] = "";
        if (l.table_differing >= 0) std::snprintf(table, sizeof table, " (table: %d of 256 entries differ)", l.table_differing);
        std::snprintf(line, sizeof line, "  %-16s %-58s %6u  max %g q, %u differ%s   %s\n", l.name.c_str(), l.op.c_str(),
                      l.elements, l.max_abs_diff, l.differing, table, l.ok ? "ok" : "DISAGREES");
      } else {
        std::snprintf(line, sizeof line, "  %-16s %-58s %6u  rel %.2e (max|diff| %.2e), %u differ   %s\n",
                      l.name.c_str(), l.op.c_str(), l.elements, l.rel, l.max_abs_diff, l.differing,
                      l.ok ? "ok" : "DISAGREES");
      }
      s += line;
    }
    if (n.layers.back().int8) {
      std::snprintf(line, sizeof line, "  whole chain from the same input: max %g q, %u of %u differ\n",
                    n.chain_max_abs_diff, n.chain_differing, n.layers.back().elements);
    } else {
      std::snprintf(line, sizeof line, "  whole chain from the same input: rel %.2e (max|diff| %.2e), %u of %u differ\n",
                    n.chain_rel, n.chain_max_abs_diff, n.chain_differing, n.layers.back().elements);
    }
    s += line;
  }
  return s;
}

}  // namespace rbd::bench::xnn
