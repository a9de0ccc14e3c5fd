#include "model/array_fusion.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace gyrod {

const char* to_string(MemberHealth h) {
    switch (h) {
        case MemberHealth::Healthy: return "healthy";
        case MemberHealth::Disagrees: return "disagrees";
        case MemberHealth::NoData: return "no-data";
    }
    return "?";
}

ArrayFusion::ArrayFusion(const ArrayOptions& options, size_t members, double grid_rate_hz)
    : opt_(options), n_(std::min(members, kMaxArrayMembers)), period_ns_(int64_t(std::llround(1e9 / grid_rate_hz))) {
    assert(members >= 1 && members <= kMaxArrayMembers && grid_rate_hz > 0);
    window_slots_ = std::max(1, int(std::lround(opt_.fault_window_s * grid_rate_hz)));
    for (size_t i = 0; i < n_; ++i) m_[i].slots.resize(kSlots);
}

int64_t ArrayFusion::slot_of(int64_t t_ns) const {
    const int64_t d = t_ns - origin_ns_;
    return d >= 0 ? d / period_ns_ : -1 - (-d - 1) / period_ns_;
}

void ArrayFusion::add(size_t i, const ArrayMemberInput& in, int64_t now_ns) {
    if (i >= n_) return;
    if (!have_origin_) {  // the grid starts at the first sample of any member
        origin_ns_ = in.t_ns;
        start_arrival_ns_ = now_ns;
        have_origin_ = true;
    }
    m_[i].arrival_ns = now_ns;
    const int64_t k = slot_of(in.t_ns);
    if (k < next_slot_) return;  // its slot was already served without it: late data is dropped, not reused
    Member& m = m_[i];
    Slot& s = m.slots[size_t(k) & (kSlots - 1)];
    if (s.index != k) s = Slot{k};
    s.corrected += in.corrected_rad_s;
    s.raw += in.raw_rad_s;
    s.bias += in.bias_rad_s;
    s.sigma += in.sigma_rad_s;
    s.floor += in.sigma_floor_rad_s;
    ++s.n;
    m.newest_slot = std::max(m.newest_slot, k);
    newest_slot_ = std::max(newest_slot_, k);
}

// A member keeps up while it delivers: it has sent within max_stall_s (one
// that has not sent yet gets that long from the array's first sample).
bool ArrayFusion::keeps_up(size_t i, int64_t now_ns) const {
    const int64_t since = m_[i].newest_slot >= 0 ? m_[i].arrival_ns : start_arrival_ns_;
    return double(now_ns - since) * 1e-9 <= opt_.max_stall_s;
}

// A slot is served once every member that keeps up has moved past it.
bool ArrayFusion::ready(int64_t slot, int64_t now_ns) const {
    if (newest_slot_ <= slot) return false;
    if (newest_slot_ - slot > int64_t(kSlots / 2)) return true;  // the ring holds no more
    for (size_t i = 0; i < n_; ++i)
        if (keeps_up(i, now_ns) && m_[i].newest_slot <= slot) return false;
    return true;
}

bool ArrayFusion::next(ArraySample& out, int64_t now_ns) {
    if (!have_origin_) return false;
    if (next_slot_ < newest_slot_ - int64_t(kSlots / 2)) next_slot_ = newest_slot_ - int64_t(kSlots / 2);
    while (ready(next_slot_, now_ns)) {
        const int64_t k = next_slot_++;
        SlotMeans sm;
        gather_slot(k, now_ns, sm);
        weigh_slot(sm);
        const ArraySample s = fuse_slot(k, sm);
        if (++window_fill_ >= window_slots_) {
            judge_window();
            window_fill_ = 0;
        }
        if (s.contributors == 0) continue;  // nobody healthy had data: nothing to serve for this slot
        out = s;
        return true;
    }
    return false;
}

void ArrayFusion::gather_slot(int64_t k, int64_t now_ns, SlotMeans& sm) {
    for (size_t i = 0; i < n_; ++i) {
        Member& m = m_[i];
        const Slot& s = m.slots[size_t(k) & (kSlots - 1)];
        sm.has[i] = s.index == k && s.n > 0;
        const bool stalled = !keeps_up(i, now_ns) && m.newest_slot <= k;
        if (stalled && state_[i].health != MemberHealth::NoData) {
            state_[i].health = MemberHealth::NoData;
            state_[i].excluded_at_ns = origin_ns_ + (k + 1) * period_ns_;
            ++state_[i].exclusions;
            m.health_changed = true;
            m.agreeing = 0;
        } else if (!stalled && state_[i].health == MemberHealth::NoData) {
            state_[i].health = MemberHealth::Disagrees;  // back, but it must agree before it counts
        }
        if (!sm.has[i]) continue;
        sm.mean[i] = s.corrected / double(s.n);
        sm.raw[i] = s.raw / double(s.n);
        sm.bias[i] = s.bias / double(s.n);
        sm.sigma[i] = s.sigma / double(s.n);
        sm.floor[i] = s.floor / double(s.n);
        if (m.have_prev) {
            const double d2 = (sm.mean[i] - m.prev).squaredNorm() / 3 / 2;  // per axis, halved: white noise
            m.diff_var = m.diff_var == 0 ? d2 : m.diff_var + 0.01 * (d2 - m.diff_var);
        }
        m.prev = sm.mean[i];
        m.have_prev = true;
        m.win_sum += sm.mean[i];
        m.win_sigma2 += sm.sigma[i].cwiseProduct(sm.sigma[i]);
        ++m.win_n;
    }
}

// The weights of the healthy members. A variance is floored at half the
// members' median, so a stuck member (no noise) cannot take the weight.
void ArrayFusion::weigh_slot(SlotMeans& sm) const {
    std::array<double, kMaxArrayMembers> vars{};
    size_t nv = 0;
    for (size_t i = 0; i < n_; ++i)
        if (sm.has[i] && state_[i].health == MemberHealth::Healthy && m_[i].diff_var > 0) vars[nv++] = m_[i].diff_var;
    std::sort(vars.begin(), vars.begin() + long(nv));
    const double floor_var = nv > 0 ? 0.5 * vars[nv / 2] : 0;
    for (size_t i = 0; i < n_; ++i) {
        if (!sm.has[i] || state_[i].health != MemberHealth::Healthy) continue;
        const double var = std::max(m_[i].diff_var, floor_var);
        sm.weight[i] = opt_.auto_weights && var > 0 ? 1.0 / var : 1.0;
    }
}

ArraySample ArrayFusion::fuse_slot(int64_t k, const SlotMeans& sm) {
    double wsum = 0;
    for (size_t i = 0; i < n_; ++i) wsum += sm.weight[i];
    ArraySample s;
    s.t_ns = origin_ns_ + (k + 1) * period_ns_;
    Vec3 var = Vec3::Zero();
    double common_floor = 0, noise_var = 0;
    for (size_t i = 0; i < n_; ++i) {
        state_[i].weight = wsum > 0 ? sm.weight[i] / wsum : 0;
        state_[i].noise_rad_s = std::sqrt(m_[i].diff_var);
        if (sm.weight[i] == 0) continue;
        const double wi = sm.weight[i] / wsum;
        s.corrected_rad_s += wi * sm.mean[i];
        s.raw_rad_s += wi * sm.raw[i];
        s.bias_rad_s += wi * sm.bias[i];
        // The members' estimation errors are independent; their wander is not.
        const Vec3 own =
            (sm.sigma[i].cwiseProduct(sm.sigma[i]) - Vec3::Constant(sm.floor[i] * sm.floor[i])).cwiseMax(0.0);
        var += wi * wi * own;
        noise_var += wi * wi * m_[i].diff_var;
        common_floor += wi * sm.floor[i];
        ++s.contributors;
    }
    s.sigma_rad_s = (var + Vec3::Constant(common_floor * common_floor)).cwiseSqrt();
    s.noise_rad_s = std::sqrt(noise_var);
    return s;
}

// Each member's window mean against the median of the other healthy
// members' (one bad member cannot drag the reference): beyond fault_sigmas of
// the difference's uncertainty (the noise of both, and the bias sigma each
// serves: an uncalibrated member is judged loosely), plus a floor and a
// fraction of the rate under motion, it is out. Verdicts are taken for all,
// then applied, and never so that fewer than half the members would serve.
void ArrayFusion::judge_window() {
    std::array<int, kMaxArrayMembers> verdict{};  // +1 out, -1 agrees, 0 neither
    std::array<Vec3, kMaxArrayMembers> means{};
    for (size_t j = 0; j < n_; ++j)
        if (m_[j].win_n > 0) means[j] = m_[j].win_sum / double(m_[j].win_n);
    for (size_t i = 0; i < n_; ++i) {
        const Member& m = m_[i];
        if (m.win_n == 0 || state_[i].health == MemberHealth::NoData) continue;
        std::array<double, kMaxArrayMembers> axis{};
        size_t count = 0;
        double var_others = 0;
        Vec3 bias_var_others = Vec3::Zero();
        for (size_t j = 0; j < n_; ++j)
            if (j != i && m_[j].win_n > 0 && state_[j].health == MemberHealth::Healthy) {
                var_others += m_[j].diff_var / double(m_[j].win_n);
                bias_var_others += m_[j].win_sigma2 / double(m_[j].win_n);
                ++count;
            }
        // Two members cannot say which of them is wrong: judging needs two others.
        if (count < 2) continue;
        double worst = 0;
        bool out = false, agrees = true;
        for (int a = 0; a < 3; ++a) {
            // The median's variance: about pi/2 times the mean's.
            const double sd = std::sqrt(m.diff_var / double(m.win_n) + m.win_sigma2[a] / double(m.win_n) +
                                        1.5708 * (var_others + bias_var_others[a]) / double(count * count));
            size_t k = 0;
            for (size_t j = 0; j < n_; ++j)
                if (j != i && m_[j].win_n > 0 && state_[j].health == MemberHealth::Healthy) axis[k++] = means[j][a];
            std::sort(axis.begin(), axis.begin() + long(k));
            const double median = k % 2 ? axis[k / 2] : (axis[k / 2 - 1] + axis[k / 2]) / 2;
            const double diff = std::fabs(means[i][a] - median);
            const double margin = diff - opt_.fault_floor_rad_s - opt_.fault_rate_fraction * std::fabs(median);
            worst = std::max(worst, sd > 0 ? diff / sd : 0);
            if (margin > opt_.fault_sigmas * sd) out = true;
            // Taken back on evidence from slow rates only: motion's allowance would hide the fault.
            if (diff - opt_.fault_floor_rad_s > 0.5 * opt_.fault_sigmas * sd) agrees = false;
        }
        state_[i].disagreement_sigmas = worst;
        verdict[i] = out ? 1 : agrees ? -1 : 0;
    }
    size_t healthy_after = 0;
    for (size_t i = 0; i < n_; ++i) healthy_after += state_[i].health == MemberHealth::Healthy && verdict[i] != 1;
    const bool may_exclude = 2 * healthy_after >= n_;  // else the reference itself is in doubt
    for (size_t i = 0; i < n_; ++i) {
        Member& m = m_[i];
        if (state_[i].health == MemberHealth::Healthy && verdict[i] == 1 && may_exclude) {
            state_[i].health = MemberHealth::Disagrees;
            state_[i].excluded_at_ns = origin_ns_ + next_slot_ * period_ns_;
            ++state_[i].exclusions;
            m.health_changed = true;
            m.agreeing = 0;
        } else if (state_[i].health == MemberHealth::Disagrees) {
            m.agreeing = verdict[i] == -1 ? m.agreeing + 1 : 0;
            if (m.agreeing >= opt_.rejoin_windows) {
                state_[i].health = MemberHealth::Healthy;
                m.health_changed = true;
            }
        }
        m.win_sum = m.win_sigma2 = Vec3::Zero();
        m.win_n = 0;
    }
}

size_t ArrayFusion::healthy() const {
    size_t n = 0;
    for (size_t i = 0; i < n_; ++i) n += state_[i].health == MemberHealth::Healthy;
    return n;
}

bool ArrayFusion::take_health_change(size_t& member) {
    for (size_t i = 0; i < n_; ++i)
        if (m_[i].health_changed) {
            m_[i].health_changed = false;
            member = i;
            return true;
        }
    return false;
}

}  // namespace gyrod
