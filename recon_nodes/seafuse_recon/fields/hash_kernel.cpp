// Fused multiresolution hash encoding on the CPU (forward, and the table gradient).
//
// The same arithmetic as HashEncoding.forward in PyTorch, one pass per point instead of a dozen
// [N x L x 8] temporaries: the 8 corner indices and trilinear weights are computed in registers,
// the table rows gathered and summed. The table gradient is accumulated per level, one thread
// per level, because each level owns a disjoint slice of the table: no atomics are needed.
#include <torch/extension.h>

#include <ATen/Parallel.h>

#include <cmath>
#include <cstdint>

namespace {

constexpr uint32_t kPrimeY = 2654435761u;
constexpr uint32_t kPrimeZ = 805459861u;

struct Corners {
  int64_t index[8];
  float weight[8];
};

// Corner c takes the upper neighbour on x, y, z where bit 0, 1, 2 of c is set. The per-axis terms of the
// index (hash products) and of the weight are computed once for both neighbours, not once per corner.
inline void corners(const float* p, float res, bool dense, uint32_t table_mask, Corners* out) {
  int64_t base[3];
  float frac[3];
  for (int a = 0; a < 3; ++a) {
    const float s = std::fmin(std::fmax(p[a], 0.0f), 1.0f) * res;
    const float b = std::fmin(std::floor(s), res - 1.0f);
    base[a] = static_cast<int64_t>(b);
    frac[a] = s - b;
  }
  const float wx[2] = {1.0f - frac[0], frac[0]}, wy[2] = {1.0f - frac[1], frac[1]}, wz[2] = {1.0f - frac[2], frac[2]};
  if (dense) {
    const int64_t side = static_cast<int64_t>(res) + 1;
    const int64_t ix[2] = {base[0], base[0] + 1};
    const int64_t iy[2] = {base[1] * side, (base[1] + 1) * side};
    const int64_t iz[2] = {base[2] * side * side, (base[2] + 1) * side * side};
    for (int c = 0; c < 8; ++c) {
      out->index[c] = ix[c & 1] + iy[(c >> 1) & 1] + iz[(c >> 2) & 1];
      out->weight[c] = wx[c & 1] * wy[(c >> 1) & 1] * wz[(c >> 2) & 1];
    }
  } else {
    const uint32_t hx[2] = {static_cast<uint32_t>(base[0]), static_cast<uint32_t>(base[0] + 1)};
    const uint32_t hy[2] = {static_cast<uint32_t>(base[1]) * kPrimeY, static_cast<uint32_t>(base[1] + 1) * kPrimeY};
    const uint32_t hz[2] = {static_cast<uint32_t>(base[2]) * kPrimeZ, static_cast<uint32_t>(base[2] + 1) * kPrimeZ};
    for (int c = 0; c < 8; ++c) {
      out->index[c] = static_cast<int64_t>((hx[c & 1] ^ hy[(c >> 1) & 1] ^ hz[(c >> 2) & 1]) & table_mask);
      out->weight[c] = wx[c & 1] * wy[(c >> 1) & 1] * wz[(c >> 2) & 1];
    }
  }
}

void check(const torch::Tensor& points, const torch::Tensor& table, const torch::Tensor& resolutions,
           const torch::Tensor& level_weights) {
  TORCH_CHECK(points.device().is_cpu() && table.device().is_cpu(), "hash_kernel: CPU tensors only");
  TORCH_CHECK(points.scalar_type() == torch::kFloat32 && table.scalar_type() == torch::kFloat32,
              "hash_kernel: float32 only");
  TORCH_CHECK(points.dim() == 2 && points.size(1) == 3 && points.is_contiguous(), "points: contiguous [N x 3]");
  TORCH_CHECK(table.dim() == 2 && table.is_contiguous(), "table: contiguous [L*T x F]");
  TORCH_CHECK(resolutions.numel() == level_weights.numel(), "one resolution and one weight per level");
}

// What both passes read per level: resolutions and coarse-to-fine weights as float32, and the hash mask.
struct Levels {
  torch::Tensor res, weights;
  uint32_t mask;
};

Levels levels_of(const torch::Tensor& points, const torch::Tensor& table, const torch::Tensor& resolutions,
                 const torch::Tensor& level_weights, int64_t table_size) {
  check(points, table, resolutions, level_weights);
  return {resolutions.to(torch::kFloat32).contiguous(), level_weights.to(torch::kFloat32).contiguous(),
          static_cast<uint32_t>(table_size - 1)};
}

}  // namespace

// points [N x 3] in [0, 1]^3, table [L*T x F] -> features [N x L*F].
torch::Tensor hash_forward(torch::Tensor points, torch::Tensor table, torch::Tensor resolutions,
                           torch::Tensor level_weights, int64_t num_dense, int64_t table_size) {
  const Levels lv = levels_of(points, table, resolutions, level_weights, table_size);
  const int64_t n = points.size(0), levels = resolutions.numel(), feats = table.size(1);
  auto out = torch::zeros({n, levels * feats}, points.options());
  const float* p = points.data_ptr<float>();
  const float* t = table.data_ptr<float>();
  const float* r = lv.res.data_ptr<float>();
  const float* w = lv.weights.data_ptr<float>();
  float* o = out.data_ptr<float>();
  const uint32_t mask = lv.mask;
  at::parallel_for(0, n, 1024, [&](int64_t begin, int64_t end) {
    Corners cs;
    for (int64_t i = begin; i < end; ++i) {
      for (int64_t l = 0; l < levels; ++l) {
        corners(p + 3 * i, r[l], l < num_dense, mask, &cs);
        const float* level_table = t + l * table_size * feats;
        float* dst = o + i * levels * feats + l * feats;
        if (feats == 2) {  // the shipped layout: both sums stay in registers, the level weight applied once
          float a0 = 0.0f, a1 = 0.0f;
          for (int c = 0; c < 8; ++c) {
            const float* row = level_table + cs.index[c] * 2;
            a0 += cs.weight[c] * row[0];
            a1 += cs.weight[c] * row[1];
          }
          dst[0] = a0 * w[l];
          dst[1] = a1 * w[l];
          continue;
        }
        for (int c = 0; c < 8; ++c) {
          const float cw = cs.weight[c] * w[l];
          const float* row = level_table + cs.index[c] * feats;
          for (int64_t f = 0; f < feats; ++f) dst[f] += cw * row[f];
        }
      }
    }
  });
  return out;
}

// d loss / d table from d loss / d features [N x L*F] (the points get no gradient).
torch::Tensor hash_backward(torch::Tensor grad_out, torch::Tensor points, torch::Tensor table,
                            torch::Tensor resolutions, torch::Tensor level_weights, int64_t num_dense,
                            int64_t table_size) {
  const Levels lv = levels_of(points, table, resolutions, level_weights, table_size);
  const int64_t n = points.size(0), levels = resolutions.numel(), feats = table.size(1);
  auto g = grad_out.to(torch::kFloat32).contiguous();
  auto grad_table = torch::zeros_like(table);
  const float* p = points.data_ptr<float>();
  const float* go = g.data_ptr<float>();
  const float* r = lv.res.data_ptr<float>();
  const float* w = lv.weights.data_ptr<float>();
  float* gt = grad_table.data_ptr<float>();
  const uint32_t mask = lv.mask;
  at::parallel_for(0, levels, 1, [&](int64_t begin, int64_t end) {
    Corners cs;
    for (int64_t l = begin; l < end; ++l) {
      float* level_grad = gt + l * table_size * feats;
      for (int64_t i = 0; i < n; ++i) {
        corners(p + 3 * i, r[l], l < num_dense, mask, &cs);
        const float* src = go + i * levels * feats + l * feats;
        if (feats == 2) {  // as in the forward pass
          const float g0 = src[0] * w[l], g1 = src[1] * w[l];
          for (int c = 0; c < 8; ++c) {
            float* row = level_grad + cs.index[c] * 2;
            row[0] += cs.weight[c] * g0;
            row[1] += cs.weight[c] * g1;
          }
          continue;
        }
        for (int c = 0; c < 8; ++c) {
          const float cw = cs.weight[c] * w[l];
          float* row = level_grad + cs.index[c] * feats;
          for (int64_t f = 0; f < feats; ++f) row[f] += cw * src[f];
        }
      }
    }
  });
  return grad_table;
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("forward", &hash_forward, "hash encoding forward (CPU, float32)");
  m.def("backward", &hash_backward, "hash encoding table gradient (CPU, float32)");
}
