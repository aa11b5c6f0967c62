// ContactModel<D> for every registered law: the law's loops compiled per instruction set.
#include "engine/sim/contact_model.hpp"

#include <algorithm>
#include <array>
#include <cstring>
#include <vector>

#include "engine/sim/kernels_impl.hpp"

namespace grainflow {
namespace {

template <class Law, int D, bool Multi>
bool slot_forces_base(const SlotForceArgs<D>& a, const typename Law::Params* p, std::size_t b, std::size_t e) {
  return kernels::slot_forces_body<Law, D, Multi>(a, p, b, e);
}
template <class Law, int D, bool Multi>
bool cross_forces_base(const SlotForceArgs<D>& a, const typename Law::Params* p, std::size_t b, std::size_t e) {
  return kernels::cross_forces_body<Law, D, Multi>(a, p, b, e);
}
template <class Law, int D, bool Multi>
void pair_twice_base(const PairTwiceArgs<D>& a, const typename Law::Params* p, std::size_t b, std::size_t e) {
  kernels::pair_twice_body<Law, D, Multi>(a, p, b, e);
}
template <class Law, int D, bool Multi>
int wall_forces_base(const WallForceArgs<D>& a, const typename Law::Params* p, std::size_t b, std::size_t e) {
  return kernels::wall_forces_body<Law, D, Multi>(a, p, b, e);
}
// The packed kernels write no per-contact output but the gather's slot forces (a step that
// books contacts for a frame or the energy budget takes the scalar kernel).
template <int D>
bool packable(const SlotForceArgs<D>& a) {
  return a.out.fn == nullptr && a.out.sliding == nullptr && a.out.bud_dn == nullptr && a.out.force == nullptr &&
         (a.u_f == nullptr || a.force == nullptr);
}
#if GRAINFLOW_AVX2_KERNELS
template <class Law, int D, bool Multi>
GRAINFLOW_TARGET_AVX2 bool slot_forces_avx2(const SlotForceArgs<D>& a, const typename Law::Params* p, std::size_t b,
                                            std::size_t e) {
  if constexpr (!Multi && law_packs<Law, D>)
    if (packable(a))
      return a.cross_f ? kernels::slot_forces_packed<Law, D, true>(a, p, b, e)
                       : kernels::slot_forces_packed<Law, D, false>(a, p, b, e);
  return kernels::slot_forces_body<Law, D, Multi>(a, p, b, e);
}
template <class Law, int D, bool Multi>
GRAINFLOW_TARGET_AVX2 bool cross_forces_avx2(const SlotForceArgs<D>& a, const typename Law::Params* p, std::size_t b,
                                             std::size_t e) {
  return kernels::cross_forces_body<Law, D, Multi>(a, p, b, e);
}
template <class Law, int D, bool Multi>
GRAINFLOW_TARGET_AVX2 void pair_twice_avx2(const PairTwiceArgs<D>& a, const typename Law::Params* p, std::size_t b,
                                           std::size_t e) {
  kernels::pair_twice_body<Law, D, Multi>(a, p, b, e);
}
template <class Law, int D, bool Multi>
GRAINFLOW_TARGET_AVX2 int wall_forces_avx2(const WallForceArgs<D>& a, const typename Law::Params* p, std::size_t b,
                                           std::size_t e) {
  return kernels::wall_forces_body<Law, D, Multi>(a, p, b, e);
}
#endif
#if GRAINFLOW_AVX512_KERNELS
// AVX-512: the packed kernel with its wide candidate test (a law that packs in D, one material,
// tiled or not); any other step as AVX2's.
template <class Law, int D>
GRAINFLOW_TARGET_AVX512 bool slot_forces_avx512(const SlotForceArgs<D>& a, const typename Law::Params* p, std::size_t b,
                                                std::size_t e) {
  if (packable(a)) {
    if (a.cross_f == nullptr) return kernels::slot_forces_packed_wide<Law, D, false, true>(a, p, b, e);
    return kernels::slot_forces_packed_wide<Law, D, true, true>(a, p, b, e);
  }
  return slot_forces_avx2<Law, D, false>(a, p, b, e);
}
#endif
template <int D, bool Multi>
int wall_forces_mixed_base(const WallForceArgs<D>& a, const ContactParams* p, std::size_t b, std::size_t e) {
  return kernels::wall_forces_mixed_body<D, Multi>(a, p, b, e);
}
#if GRAINFLOW_AVX2_KERNELS
template <int D, bool Multi>
GRAINFLOW_TARGET_AVX2 int wall_forces_mixed_avx2(const WallForceArgs<D>& a, const ContactParams* p, std::size_t b,
                                                 std::size_t e) {
  return kernels::wall_forces_mixed_body<D, Multi>(a, p, b, e);
}
#endif

// Sizes of a law's records, in doubles.
template <class Law, int D>
constexpr std::size_t history_doubles = sizeof(typename Law::template History<D>) / sizeof(double);
template <class Law>
constexpr std::size_t constant_doubles = sizeof(typename Law::PairConstants) / sizeof(double);

template <class Law, int D>
class ContactModelFor final : public ContactModel<D> {
  using Params = typename Law::Params;
  using History = typename Law::template History<D>;
  using Constants = typename Law::PairConstants;
  static_assert(sizeof(History) % sizeof(double) == 0 && sizeof(Constants) % sizeof(double) == 0,
                "a law's History and PairConstants are plain doubles");

 public:
  explicit ContactModelFor(const MaterialConfig& m, Isa isa) : nm_(static_cast<std::size_t>(m.count())) {
    pairs_.resize(nm_ * nm_);
    // Symmetric by construction: a pair is evaluated from either side (pair-twice mode) with
    // the same bits.
    for (std::size_t a = 0; a < nm_; ++a)
      for (std::size_t b = a; b < nm_; ++b)
        pairs_[nm_ * a + b] = pairs_[nm_ * b + a] = m.pair(static_cast<int>(a), static_cast<int>(b));
    walls_.resize(6 * nm_);
    for (std::size_t w = 0; w < 6; ++w)
      for (std::size_t a = 0; a < nm_; ++a) walls_[nm_ * w + a] = m.wall_params(w, static_cast<int>(a));
    const double lever = m.lever_arm == LeverArm::radius ? 0.0 : 0.5;
    for (auto& p : pairs_) p.lever_overlap = lever;
    for (auto& p : walls_) p.lever_overlap = lever;
    for (auto& p : pairs_) Law::prepare(p);
    // Each wall's law: the grains' unless [walls] or [walls.<wall>] names another; then the
    // wall loop dispatches per wall and the slots take the largest of those laws' records.
    wall_cs_ = constant_doubles<Law>;
    wall_hs_ = history_doubles<Law, D>;
    for (std::size_t w = 0; w < 6; ++w) {
      wall_law_[w] = m.wall_law(static_cast<int>(w));
      mixed_walls_ |= wall_law_[w] != m.law;
    }
    for (std::size_t w = 0; w < 6; ++w)
      with_law(wall_law_[w], [&](auto l) {
        using L = decltype(l);
        for (std::size_t a = 0; a < nm_; ++a) L::prepare(walls_[nm_ * w + a]);
        wall_rolls_ |= law_rolls<L>;
        if (mixed_walls_) {
          wall_cs_ = std::max(wall_cs_, constant_doubles<L>);
          wall_hs_ = std::max(wall_hs_, history_doubles<L, D>);
        }
      });
    k_ = {{slot_forces_base<Law, D, false>, slot_forces_base<Law, D, true>},
          {cross_forces_base<Law, D, false>, cross_forces_base<Law, D, true>},
          {pair_twice_base<Law, D, false>, pair_twice_base<Law, D, true>},
          {wall_forces_base<Law, D, false>, wall_forces_base<Law, D, true>},
          {wall_forces_mixed_base<D, false>, wall_forces_mixed_base<D, true>}};
#if GRAINFLOW_AVX2_KERNELS
    if (isa != Isa::sse2)
      k_ = {{slot_forces_avx2<Law, D, false>, slot_forces_avx2<Law, D, true>},
            {cross_forces_avx2<Law, D, false>, cross_forces_avx2<Law, D, true>},
            {pair_twice_avx2<Law, D, false>, pair_twice_avx2<Law, D, true>},
            {wall_forces_avx2<Law, D, false>, wall_forces_avx2<Law, D, true>},
            {wall_forces_mixed_avx2<D, false>, wall_forces_mixed_avx2<D, true>}};
#endif
#if GRAINFLOW_AVX512_KERNELS
    if constexpr (law_packs<Law, D>)
      if (isa == Isa::avx512) k_.slot_forces[0] = slot_forces_avx512<Law, D>;
#endif
    (void)isa;
  }
  const char* name() const override { return Law::name; }
  bool rolls() const override { return law_rolls<Law>; }
  bool wall_rolls() const override { return wall_rolls_; }
  std::size_t wall_history_stride() const override { return wall_hs_; }
  std::size_t wall_constant_stride() const override { return wall_cs_; }
  const char* wall_law_name(int w) const override { return law_info(wall_law_[static_cast<std::size_t>(w)]).name; }
  int materials() const override { return static_cast<int>(nm_); }
  std::size_t history_stride() const override { return sizeof(History) / sizeof(double); }
  std::size_t constant_stride() const override { return sizeof(Constants) / sizeof(double); }
  // Grain pairs: materials a and b; a wall: its id and the grain's material a.
  const Params& params(int who, int a, int b) const {
    const auto ua = static_cast<std::size_t>(a);
    return who < 0 ? pairs_[nm_ * ua + static_cast<std::size_t>(b)] : walls_[nm_ * static_cast<std::size_t>(who) + ua];
  }
  // A wall's questions go to its own law (the grains' law unless [walls.<wall>] names another).
  template <class F>
  decltype(auto) law_of(int who, F&& f) const {
    if (who < 0) return f(Law{});
    return with_law(wall_law_[static_cast<std::size_t>(who)], f);
  }
  double contact_time(int who, int a, int b, double m_eff, double r_eff) const override {
    return law_of(who, [&](auto l) { return decltype(l)::contact_time(params(who, a, b), m_eff, r_eff); });
  }
  void pair_constants(int who, int a, double m_eff, double r_eff, double* out) const override {
    law_of(who, [&](auto l) {
      const auto c = decltype(l)::pair_constants(params(who, a, a), m_eff, r_eff);
      std::memcpy(out, &c, sizeof c);
    });
  }
  void pair_constants_rows(const std::uint32_t* row, const std::uint32_t* partner, const double* mass,
                           const double* radius, const std::uint8_t* material, std::size_t b, std::size_t e,
                           double* out) const override {
    constexpr std::size_t cs = sizeof(Constants) / sizeof(double);
    for (std::size_t i = b; i < e; ++i)
      for (std::uint32_t k = row[i]; k < row[i + 1]; ++k) {
        const double mi = mass[i], mj = mass[partner[k]];
        const double ri = radius[i], rj = radius[partner[k]];
        const Params& p = nm_ == 1 ? pairs_[0] : pairs_[nm_ * material[i] + material[partner[k]]];
        kernels::store_doubles(out + cs * k, Law::pair_constants(p, mi * mj / (mi + mj), ri * rj / (ri + rj)));
      }
  }
  double stored_energy(int who, int a, int b, const double* constants, double delta,
                       const double* history) const override {
    return law_of(who, [&](auto l) {
      using L = decltype(l);
      typename L::template History<D> h;
      std::memcpy(&h, history, sizeof h);
      typename L::PairConstants c;
      std::memcpy(&c, constants, sizeof c);
      return L::stored_energy(params(who, a, b), c, delta, h);
    });
  }
  bool can_slide(int who, int a, int b) const override {
    return law_of(who, [&](auto l) { return decltype(l)::can_slide(params(who, a, b)); });
  }
  bool slot_forces(const SlotForceArgs<D>& a, std::size_t b, std::size_t e) const override {
    return k_.slot_forces[nm_ > 1](a, pairs_.data(), b, e);
  }
  bool cross_forces(const SlotForceArgs<D>& a, std::size_t b, std::size_t e) const override {
    return k_.cross_forces[nm_ > 1](a, pairs_.data(), b, e);
  }
  void pair_twice(const PairTwiceArgs<D>& a, std::size_t b, std::size_t e) const override {
    k_.pair_twice[nm_ > 1](a, pairs_.data(), b, e);
  }
  int wall_forces(const WallForceArgs<D>& a, std::size_t b, std::size_t e) const override {
    if (!mixed_walls_) return k_.wall_forces[nm_ > 1](a, walls_.data(), b, e);
    WallForceArgs<D> m = a;
    for (std::size_t w = 0; w < 2 * D; ++w) m.law_of_wall[w] = static_cast<std::uint8_t>(wall_law_[w]);
    m.constant_stride = wall_cs_;
    m.history_stride = wall_hs_;
    return k_.wall_forces_mixed[nm_ > 1](m, walls_.data(), b, e);
  }

 private:
  std::size_t nm_;
  std::vector<Params> pairs_;  // by (material a, material b)
  std::vector<Params> walls_;  // by (wall id, material)
  std::array<LawKind, 6> wall_law_{};
  bool mixed_walls_ = false, wall_rolls_ = false;
  std::size_t wall_cs_ = 0, wall_hs_ = 0;
  ContactKernels<Law, D> k_;
};

}  // namespace

template <int D>
std::unique_ptr<ContactModel<D>> make_contact_model(const MaterialConfig& m, Isa isa) {
  return with_law(m.law, [&](auto l) -> std::unique_ptr<ContactModel<D>> {
    using Law = decltype(l);
    return std::make_unique<ContactModelFor<Law, D>>(m, isa);
  });
}

template std::unique_ptr<ContactModel<2>> make_contact_model<2>(const MaterialConfig&, Isa);
template std::unique_ptr<ContactModel<3>> make_contact_model<3>(const MaterialConfig&, Isa);

}  // namespace grainflow
