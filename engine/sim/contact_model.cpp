// ContactModel<D> for every registered law: the law's loops compiled per instruction set.
#include "engine/sim/contact_model.hpp"

#include <cstring>

#include "engine/sim/kernels_impl.hpp"

namespace grainflow {
namespace {

template <class Law, int D>
bool slot_forces_base(const SlotForceArgs<D>& a, const typename Law::Params& p, std::size_t b, std::size_t e) {
  return kernels::slot_forces_body<Law, D>(a, p, b, e);
}
template <class Law, int D>
void pair_twice_base(const PairTwiceArgs<D>& a, const typename Law::Params& p, std::size_t b, std::size_t e) {
  kernels::pair_twice_body<Law, D>(a, p, b, e);
}
template <class Law, int D>
int wall_forces_base(const WallForceArgs<D>& a, const typename Law::Params* p, std::size_t b, std::size_t e) {
  return kernels::wall_forces_body<Law, D>(a, p, b, e);
}
#if GRAINFLOW_AVX2_KERNELS
template <class Law, int D>
GRAINFLOW_TARGET_AVX2 bool slot_forces_avx2(const SlotForceArgs<D>& a, const typename Law::Params& p, std::size_t b,
                                            std::size_t e) {
  return kernels::slot_forces_body<Law, D>(a, p, b, e);
}
template <class Law, int D>
GRAINFLOW_TARGET_AVX2 void pair_twice_avx2(const PairTwiceArgs<D>& a, const typename Law::Params& p, std::size_t b,
                                           std::size_t e) {
  kernels::pair_twice_body<Law, D>(a, p, b, e);
}
template <class Law, int D>
GRAINFLOW_TARGET_AVX2 int wall_forces_avx2(const WallForceArgs<D>& a, const typename Law::Params* p, std::size_t b,
                                           std::size_t e) {
  return kernels::wall_forces_body<Law, D>(a, p, b, e);
}
#endif

template <class Law, int D>
class ContactModelFor final : public ContactModel<D> {
  using Params = typename Law::Params;
  using History = typename Law::template History<D>;
  using Constants = typename Law::PairConstants;
  static_assert(sizeof(History) % sizeof(double) == 0 && sizeof(Constants) % sizeof(double) == 0,
                "a law's History and PairConstants are plain doubles");

 public:
  ContactModelFor(const Params& grain, const std::array<Params, 6>& walls, bool avx2) : grain_(grain), walls_(walls) {
    Law::prepare(grain_);
    for (auto& w : walls_) Law::prepare(w);
    k_ = {slot_forces_base<Law, D>, pair_twice_base<Law, D>, wall_forces_base<Law, D>};
#if GRAINFLOW_AVX2_KERNELS
    if (avx2) k_ = {slot_forces_avx2<Law, D>, pair_twice_avx2<Law, D>, wall_forces_avx2<Law, D>};
#endif
    (void)avx2;
  }
  const char* name() const override { return Law::name; }
  bool rolls() const override { return law_rolls<Law>; }
  std::size_t history_stride() const override { return sizeof(History) / sizeof(double); }
  std::size_t constant_stride() const override { return sizeof(Constants) / sizeof(double); }
  const Params& params(int who) const { return who < 0 ? grain_ : walls_[static_cast<std::size_t>(who)]; }
  double contact_time(int who, double m_eff, double r_eff) const override {
    return Law::contact_time(params(who), m_eff, r_eff);
  }
  void pair_constants(int who, double m_eff, double r_eff, double* out) const override {
    const Constants c = Law::pair_constants(params(who), m_eff, r_eff);
    std::memcpy(out, &c, sizeof c);
  }
  void pair_constants_rows(const std::uint32_t* row, const std::uint32_t* partner, const double* mass,
                           const double* radius, std::size_t b, std::size_t e, double* out) const override {
    constexpr std::size_t cs = sizeof(Constants) / sizeof(double);
    for (std::size_t i = b; i < e; ++i)
      for (std::uint32_t k = row[i]; k < row[i + 1]; ++k) {
        const double mi = mass[i], mj = mass[partner[k]];
        const double ri = radius[i], rj = radius[partner[k]];
        kernels::store_doubles(out + cs * k, Law::pair_constants(grain_, mi * mj / (mi + mj), ri * rj / (ri + rj)));
      }
  }
  double stored_energy(int who, const double* constants, double delta, const double* history) const override {
    History h;
    std::memcpy(&h, history, sizeof h);
    Constants c;
    std::memcpy(&c, constants, sizeof c);
    return Law::stored_energy(params(who), c, delta, h);
  }
  bool can_slide(int who) const override { return Law::can_slide(params(who)); }
  bool slot_forces(const SlotForceArgs<D>& a, std::size_t b, std::size_t e) const override {
    return k_.slot_forces(a, grain_, b, e);
  }
  void pair_twice(const PairTwiceArgs<D>& a, std::size_t b, std::size_t e) const override {
    k_.pair_twice(a, grain_, b, e);
  }
  int wall_forces(const WallForceArgs<D>& a, std::size_t b, std::size_t e) const override {
    return k_.wall_forces(a, walls_.data(), b, e);
  }

 private:
  Params grain_;
  std::array<Params, 6> walls_;
  ContactKernels<Law, D> k_;
};

}  // namespace

std::array<ContactParams, 6> wall_params_of(const MaterialConfig& m) {
  std::array<ContactParams, 6> w;
  for (std::size_t k = 0; k < w.size(); ++k) w[k] = m.wall_params(k);
  return w;
}

template <int D>
std::unique_ptr<ContactModel<D>> make_contact_model(LawKind law, const ContactParams& grain,
                                                    const std::array<ContactParams, 6>& walls, bool avx2) {
  return with_law(law, [&](auto l) -> std::unique_ptr<ContactModel<D>> {
    using Law = decltype(l);
    return std::make_unique<ContactModelFor<Law, D>>(grain, walls, avx2);
  });
}

template std::unique_ptr<ContactModel<2>> make_contact_model<2>(LawKind, const ContactParams&,
                                                                const std::array<ContactParams, 6>&, bool);
template std::unique_ptr<ContactModel<3>> make_contact_model<3>(LawKind, const ContactParams&,
                                                                const std::array<ContactParams, 6>&, bool);

}  // namespace grainflow
