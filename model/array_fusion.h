// A virtual gyro from several IMUs on one platform (docs/arrays.md). Each
// member's bias-corrected rate, already in the common body frame, is
// block-averaged onto a time grid at the slowest member's rate; each grid
// sample is the inverse-variance weighted mean of the members that
// contributed to it, and its bias and sigma follow from theirs. A member that
// disagrees with the others beyond its noise is excluded until it agrees
// again. Storage is allocated once: add() and next() do not allocate.
#pragma once
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "model/types.h"

namespace gyrod {

constexpr size_t kMaxArrayMembers = 16;

struct ArrayOptions {
    bool auto_weights = true;           // inverse noise variance, learned online; false = equal weights
    double max_stall_s = 0.25;          // a member silent this long (arrival time) no longer holds the grid (s)
    double fault_window_s = 0.5;        // corrected rates compared over windows this long (s)
    double fault_sigmas = 6.0;          // a member is out when its mean differs beyond this many sigma (-)
    double fault_floor_rad_s = 2e-4;    // ... plus this (rad/s): alignment and quantisation
    double fault_rate_fraction = 0.02;  // ... plus this fraction of the rate: scale factors under motion (-)
    int rejoin_windows = 2;             // agreeing windows in a row to be taken back (-)
    double motion_hold_s = 0.5;         // a member's motion vote holds this long after its own window saw motion (s)
    int motion_votes = 1;               // members whose vote makes the whole array move (-)
};

enum class MemberHealth : uint8_t { Healthy, Disagrees, NoData };
const char* to_string(MemberHealth h);

struct ArrayMemberInput {
    int64_t t_ns = 0;
    Vec3 corrected_rad_s = Vec3::Zero();  // raw - bias, body frame
    Vec3 raw_rad_s = Vec3::Zero();
    Vec3 bias_rad_s = Vec3::Zero(), sigma_rad_s = Vec3::Zero();
    // The part of sigma that is bias wander (the flicker floor): temperature moves
    // the members together, so it is taken as common to them and does not average down.
    double sigma_floor_rad_s = 0;
};

struct ArraySample {
    int64_t t_ns = 0;  // the end of its grid slot
    Vec3 corrected_rad_s = Vec3::Zero(), raw_rad_s = Vec3::Zero();
    Vec3 bias_rad_s = Vec3::Zero(), sigma_rad_s = Vec3::Zero();
    double noise_rad_s = 0;   // white noise of corrected_rad_s per axis, from the members' (rad/s)
    size_t contributors = 0;  // healthy members with data in the slot
};

struct ArrayMemberState {
    MemberHealth health = MemberHealth::Healthy;
    double weight = 0;           // in the newest sample (0 when out)
    double noise_rad_s = 0;      // white noise per grid sample, learned (rad/s)
    int64_t excluded_at_ns = 0;  // sample time of the newest exclusion, 0 if never
    uint64_t exclusions = 0;
    double disagreement_sigmas = 0;  // the newest window's largest |difference| / its sigma
};

class ArrayFusion {
public:
    ArrayFusion(const ArrayOptions& options, size_t members, double grid_rate_hz);

    // A member's sample, arrived at now_ns (CLOCK_MONOTONIC): a member that
    // delivers holds the grid until it has caught up, however bursty it is.
    void add(size_t member, const ArrayMemberInput& in, int64_t now_ns);
    // The next finished grid sample, in order; false when none is ready.
    bool next(ArraySample& out, int64_t now_ns);

    size_t members() const { return n_; }
    double grid_rate_hz() const { return 1e9 / double(period_ns_); }
    int64_t origin_ns() const { return origin_ns_; }  // the grid's start: the first sample's time
    const ArrayMemberState& member(size_t i) const { return state_[i]; }
    size_t healthy() const;
    // True once, after a member's health changed (for a log line).
    bool take_health_change(size_t& member);

private:
    static constexpr size_t kSlots = 2048;  // grid slots held per member (a power of two): max_lag_s at 1 kHz
    struct Slot {
        int64_t index = -1;  // grid slot number it holds
        Vec3 corrected = Vec3::Zero(), raw = Vec3::Zero(), bias = Vec3::Zero(), sigma = Vec3::Zero();
        double floor = 0;
        int n = 0;
    };
    struct Member {
        std::vector<Slot> slots;  // kSlots, allocated once
        int64_t newest_slot = -1, arrival_ns = 0;
        bool have_prev = false;
        Vec3 prev = Vec3::Zero();
        double diff_var = 0;  // EMA of the successive differences' variance per axis, (rad/s)^2
        Vec3 win_sum = Vec3::Zero(), win_sigma2 = Vec3::Zero();  // corrected rates, and the bias variance served
        int win_n = 0;
        int agreeing = 0;
        bool health_changed = false;
    };
    // One grid slot's members: their means, and which had data in it.
    struct SlotMeans {
        std::array<Vec3, kMaxArrayMembers> mean{}, raw{}, bias{}, sigma{};
        std::array<double, kMaxArrayMembers> floor{}, weight{};
        std::array<bool, kMaxArrayMembers> has{};
    };
    void gather_slot(int64_t k, int64_t now_ns, SlotMeans& sm);  // and each member's health and noise
    void weigh_slot(SlotMeans& sm) const;                        // sm.weight: inverse noise variance, or equal
    ArraySample fuse_slot(int64_t k, const SlotMeans& sm);
    int64_t slot_of(int64_t t_ns) const;
    bool keeps_up(size_t member, int64_t now_ns) const;
    bool ready(int64_t slot, int64_t now_ns) const;
    void judge_window();

    ArrayOptions opt_;
    size_t n_;
    int64_t period_ns_;
    int64_t origin_ns_ = 0, start_arrival_ns_ = 0;
    bool have_origin_ = false;
    int64_t next_slot_ = 0;
    int64_t newest_slot_ = -1;
    int window_slots_ = 1, window_fill_ = 0;
    std::array<Member, kMaxArrayMembers> m_{};
    std::array<ArrayMemberState, kMaxArrayMembers> state_{};
};

// The array's one still decision, fed by all members' own detectors. A rigid
// platform's motion reaches every member at once, but each member's detector
// catches a slow motion at its own moments, and a member with a noisy gyro and
// no accelerometer may never catch it. So the array moves while any voting
// member's own window saw motion within the last motion_hold_s, and then every
// member treats the platform as moving: a member that missed the motion does
// not take it in as bias. The vote only withholds stillness, never grants it,
// and it reads the members' own decisions (before the veto), so it cannot feed
// on itself. Members out of the array (disagreeing, silent) have no vote, so a
// broken member that always "moves" is excluded before it can stall the rest.
class ArrayStillVote {
public:
    ArrayStillVote(size_t members, double hold_s, int votes_needed)
        : last_moving_ns_(members, kNever),
          voting_(members, 1),
          hold_ns_(int64_t(hold_s * 1e9)),
          votes_needed_(size_t(std::max(1, votes_needed))) {}
    // A member's newest own decision at sample time t_ns.
    void set_member(size_t k, bool own_moving, int64_t t_ns) {
        if (own_moving) last_moving_ns_[k] = t_ns;
    }
    void set_voting(size_t k, bool voting) { voting_[k] = voting ? 1 : 0; }
    // True when the array counts as moving at sample time t_ns.
    bool moving(int64_t t_ns) const {
        size_t votes = 0;
        for (size_t k = 0; k < last_moving_ns_.size(); ++k)
            if (voting_[k] && last_moving_ns_[k] != kNever && t_ns - last_moving_ns_[k] <= hold_ns_) ++votes;
        return votes >= votes_needed_;
    }

private:
    static constexpr int64_t kNever = INT64_MIN;
    std::vector<int64_t> last_moving_ns_;
    std::vector<uint8_t> voting_;
    int64_t hold_ns_;
    size_t votes_needed_;
};

}  // namespace gyrod
