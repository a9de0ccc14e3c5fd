// The calibration state machine: samples in, BiasEstimate out. Pure: no clock
// (sample time only), no I/O, no allocation per sample.
//
//   prior -> waiting-still -> calibrating -> calibrated -> moving <-> tracking
//
// The bias is a per-axis Kalman state, a random walk driven by bias_random_walk;
// measurements are means of still blocks. A second state per axis is the
// amplitude of a power-on transient that decays as exp(-t / tau) from the first
// sample, or takes the shape the device's earlier boots showed where they
// showed another, so the settling offset of the first blocks is not taken in
// as bias; the bias served adds what is left of it, and its sigma that part's
// uncertainty, so both hold for the moment they are served. A block is
// committed only after the following block is also still, so the samples just
// before a motion onset (which the detector sees late) never reach the estimate.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <string_view>
#include <utility>

#include "model/allan_meter.h"
#include "model/bias_prior.h"
#include "model/cnn.h"
#include "model/prior.h"
#include "model/stationarity.h"
#include "model/types.h"

namespace gyrod {

enum class CalState { Prior, WaitingStill, Calibrating, Calibrated, Moving, Tracking };
// mean: still blocks only; kalman: prior fused with still blocks; cnn: the CNN
// on the first window; fused: the CNN fused with the prior.
enum class BiasMethod { None, Prior, Mean, Kalman, Cnn, Fused };

std::string_view to_string(CalState s);
// Calibrated at least once this boot: the states after the first estimate.
inline bool is_calibrated(CalState s) {
    return s == CalState::Calibrated || s == CalState::Moving || s == CalState::Tracking;
}
std::string_view to_string(BiasMethod m);

struct CalibratorOptions {
    StationarityOptions stationarity;
    double calib_window_s = 1.0;                  // still time that makes the first estimate (s)
    double min_calib_s = 0.25;                    // with a good prior, calibrated may come after this much still (s)
    double block_s = 0.25;                        // granularity of still blocks (s)
    double target_sigma_rad_s = 1e-4;             // refining stops below this sigma (rad/s)
    double max_abs_bias_rad_s = 0.2;              // sanity limit: larger estimates are rejected (rad/s)
    double unknown_bias_sigma_rad_s = 0.05;       // sigma of the bias when nothing is known (rad/s)
    double bias_random_walk_rad_s_sqrt_s = 2e-6;  // bias process noise floor (rad/s/sqrt(s))
    double rrw_rad_s_sqrt_s = 0;        // K of the device, when known: adds to the process noise (rad/s/sqrt(s))
    double bias_instability_rad_s = 0;  // B of the device, when known: adds as a random walk reaching
                                        // twice the flicker floor's variance in 100 s (rad/s)
    double assumed_bias_instability_rad_s = 3e-5;  // B for the sigma floor when the device's is unknown (rad/s)
    // Not told B, the calibrator learns it from the device's own still data
    // (model/allan_meter.h), this boot's and earlier ones', and uses it once
    // its square is known to within this share.
    bool learn_bias_instability = true;
    double learned_bias_instability_max_error = 0.5;  // 1-sigma of (0.664 B)^2, relative (-)
    // Not told K, likewise from the same fit: a device whose bias walks is
    // otherwise served a sigma that a minute of walk leaves behind. One axis
    // of the real x_stat_6 walks at K 6.2e-5 rad/s/sqrt(s), ten times the
    // other DOTs' (tests/sim "[sigma]").
    bool learn_rate_random_walk = true;
    double learned_rrw_max_error = 0.5;      // 1-sigma of K^2, relative (-)
    bool learn_rrw_per_axis = true;          // an axis's own K where its data tell it apart from the pooled one
    double transient_sigmas = 2.0;           // 1-sigma prior of the power-on transient's amplitude, in sigmas
                                             // of a 1 s mean (-); 0 = not modelled
    double transient_tau_s = 0.5;            // the transient's settling time constant (s); longer than the
                                             // typical 0.3 s, as a too-short one costs more than a too-long
    double transient_assumed_boots = 1.0;    // the weight of transient_sigmas against a device's own boots'
                                             // transients, in boots that measured it fully (-)
    double transient_floor_fraction = 0.01;  // however quiet its boots, the variance assumed stays above this
                                             // share of the assumed one (-)
    // Settling need not take the exponential's shape, and a device's boots
    // show the shape its own takes: each bin after power-up up to
    // transient_settle_s (block_s wide, or wider to fit kMaxSettlingBins)
    // stands from the settled mean by some offset (BiasEstimate::settling).
    // Where the mean square of the offsets summed over some run of
    // neighbouring bins stands beyond the exponential's by
    // settling_shape_sigmas (its chi-square as a normal deviate), that
    // profile (the exponential's at transient_assumed_boots' weight) is the
    // shape instead.
    bool learn_settling_shape = true;
    double settling_shape_sigmas = 2.5;  // (-)
    // Below that, a shape the boots may show is not taken, but not ruled out
    // either: from this deviate up to settling_shape_sigmas the sigma takes
    // its offset on the share of boots given by the way between the two (a
    // mixture, as a neighbouring bin's). The bias served keeps the
    // exponential, so a clean device's estimate does not move.
    double settling_shape_possible_sigmas = 1.5;  // (-)
    // A wrong prior shows in the mean of all of this boot's still data, not in
    // one noisy block: a block is 1 in 370 beyond 3 sigma by chance, and each
    // such gate used to throw the estimate onto that block. The estimate
    // served is a mixture of the filter (the prior was right) and the still
    // mean alone (it was not), weighed by how well each explains the mean.
    double prior_wrong_probability = 0.01;  // before any data, that the prior is wrong (-)
    // Settling need not be the exponential modelled: it can start late, rise
    // and fall, or hold. Still data this long after power-up are taken as
    // settled whatever the shape; once there are some, the estimate served is
    // a mixture of the filter (the early data held only the exponential) and
    // the settled data with the early ones down-weighted by an offset of the
    // assumed amplitude (they held more), weighed by how far the early data's
    // mean stands from the settled one's.
    double transient_settle_s = 1.5;         // still data later than this after power-up are settled (s)
    double early_offset_probability = 0.05;  // before any data, that the early data carry more (-); 0 = off
    // A device's own boots tell how often its early data carry more: their
    // Bayes factors update a Beta prior of this mean and this weight.
    double early_offset_assumed_boots = 2.0;  // the weight of early_offset_probability, in boots (-)
    // Before any settled data, with a prior: the early data may carry an
    // offset that is still there now, which the bias served then carries.
    // Not assumed of a device whose boots have not shown offsets: the
    // probability of one in progress starts lower, and learns from the same
    // boots as early_offset_probability does.
    double offset_in_progress_probability = 0.01;  // before any data, with no boots (-); 0 = off
    double block_gate_sigmas = 5.0;                // one block this far off the state widens the state first (-)
    double process_noise_rad_s_sqrt_s() const;     // the combined random-walk density used (rad/s/sqrt(s))
    double process_noise_rad_s_sqrt_s(double rrw_rad_s_sqrt_s) const;  // the same with this K
    // The bias also wanders on time scales shorter than the estimator can follow
    // (flicker): by about B around any average of it. The sigma served never
    // claims less (rad/s).
    double sigma_floor_rad_s() const {
        return bias_instability_rad_s > 0 ? bias_instability_rad_s : assumed_bias_instability_rad_s;
    }
    // The longer an estimate averages, the more of the flicker's faster scales
    // it misses: over T s of still data (no further back than the random walk
    // lets the filter look), the floor's square times at_1s + per_ln_s
    // ln(T / 1 s), never less than once. Fitted to the sim's flicker (a bank
    // of Gauss-Markov terms, 0.3 to 3000 s) at two white noise levels
    // (tests/sim "[sigma]").
    double flicker_var_at_1s = 0.2;      // (-)
    double flicker_var_per_ln_s = 0.39;  // (-)
    // The white noise the estimate weighs its data by is the detector's (told,
    // or learned unbiased) times this: a block's mean holds a little more than
    // white noise (the flicker's fastest scales, quantization, vibration), and
    // the first seconds' transient models are fitted with it (tests/sim
    // "[sigma]" with the noise told).
    double white_noise_margin = 1.1;  // (-)
};

struct BiasEstimate {
    Vec3 bias_rad_s = Vec3::Zero();
    Vec3 sigma_rad_s = Vec3::Zero();
    CalState state = CalState::Prior;
    BiasMethod method = BiasMethod::None;
    bool still = false;         // detector, after hysteresis
    double still_s = 0;         // still time committed to the estimate this boot (s)
    double calib_window_s = 0;  // still time needed for `calibrated` (s)
    uint64_t updates = 0;       // committed still blocks
    uint64_t rejected = 0;      // blocks or samples rejected by sanity limits
    // This boot's power-on transient as its data alone tell it (the prior
    // taken out), for the device's history: the amplitude at power-on and its
    // sigma (rad/s); transient_modelled false when the data told nothing.
    bool transient_modelled = false;
    Vec3 transient_rad_s = Vec3::Zero();
    Vec3 transient_sigma_rad_s = Vec3::Zero();
    // How much more likely this boot's data are if its early still data
    // carry an offset beyond the modelled transient than if they do not
    // (natural log, summed over the axes), for the device's history; measured
    // once there are still data on both sides of transient_settle_s.
    bool early_offset_measured = false;
    double early_offset_log_bf = 0;
    // This boot's settled bias as its data alone tell it (the prior taken
    // out) and its sigma (rad/s), for the device's history: a history of
    // estimates the prior pulled together would learn too small a spread.
    // None without a prior, where the estimate served is the boot's own.
    bool has_own_bias = false;
    Vec3 own_bias_rad_s = Vec3::Zero();
    Vec3 own_sigma_rad_s = Vec3::Zero();
    // This boot's settling profile, for the device's history: measured once
    // there are still data on both sides of transient_settle_s.
    SettlingProfile settling{};
};

// The history entry of a boot whose estimate this is: its own measure of the
// bias (the prior taken out; the estimate served where it has none) and of
// the transient, which the next boots learn the device's spread and
// settling from.
BootRecord boot_record(const BiasEstimate& e, double still_s, double unix_s = 0, bool has_temp = false,
                       double temp_c = 0);

// That a boot's early still data carry an offset, before its data: the
// posterior mean of a Beta prior of mean `assumed` and weight `assumed_boots`
// (in boots) given the earlier boots' log Bayes factors (-). 0 when assumed
// is 0 (off); assumed when there are no boots.
double learned_early_offset_probability(double assumed, double assumed_boots, const std::vector<double>& log_bfs);

// Physically possible: a finite bias within max_abs_bias_rad_s on every axis,
// and a finite, positive sigma. Nothing else is served.
bool is_plausible(const Vec3& bias_rad_s, const Vec3& sigma_rad_s, double max_abs_bias_rad_s);

class Calibrator {
public:
    // cnn (optional, not owned) estimates the first still window; without it,
    // or when it cannot take the window, the classical Kalman-over-blocks stands.
    Calibrator(const CalibratorOptions& options, double rate_hz, const BiasPrior& prior = {}, CnnModel* cnn = nullptr);

    // Feeds one sample. Returns true when the estimate changed state or a
    // calibration finished (a good moment to persist).
    bool update(const ImuSample& s);
    const BiasEstimate& estimate() const { return est_; }
    // Sigma at time t_ns, including process noise since the last update and
    // the uncertainty of what is left of the power-on transient.
    Vec3 sigma_at(int64_t t_ns) const;
    // True once per finished calibration (sigma reached target or motion ended refining).
    bool take_calibration_done();
    void recalibrate();
    void set_stationary_hint(int hint) { detector_.set_hint(hint); }
    void set_motion_veto(bool veto) { detector_.set_veto(veto); }
    double sigma_floor_rad_s() const { return opt_.sigma_floor_rad_s(); }
    // B in use (rad/s): told, learned from the still data, or 0 (the assumed floor).
    double bias_instability_rad_s() const { return opt_.bias_instability_rad_s; }
    bool bias_instability_learned() const { return b_learned_; }
    // K in use per axis (rad/s/sqrt(s)): told, learned from the still data
    // (the pooled axes', or an axis's own where it walks differently), or 0.
    const Vec3& rrw_axes_rad_s_sqrt_s() const { return rrw_axes_; }
    double rrw_rad_s_sqrt_s() const { return rrw_axes_.maxCoeff(); }  // the largest axis's
    bool rrw_learned() const { return k_learned_; }
    // The Allan sums of every still stretch so far, earlier boots' included (for the state file).
    const AllanSums& allan_sums() const { return allan_.sums(); }
    // The power-on transient's prior sigma at the noise in use (rad/s): what
    // this device's boots taught, or the amplitude assumed.
    double transient_prior_sigma_rad_s(int axis) const { return std::sqrt(transient_prior_var(axis)); }
    // That the early still data carry an offset, before this boot's data:
    // early_offset_probability, as this device's boots have taught it (-).
    double early_offset_probability() const { return early_offset_probability_; }
    // That an offset is still on before the settle point: offset_in_progress_probability
    // as the same boots taught it; 0 without a prior, which it is weighed against (-).
    double offset_in_progress_probability() const { return in_progress_probability_; }
    // How many earlier boots' Bayes factors taught those two (0 without a prior).
    int early_offset_boots() const;
    double transient_settle_s() const { return opt_.transient_settle_s; }
    // The transient takes the settling shape this device's boots taught
    // (from this boot's first still sample on; its first block weighs the
    // profiles again), not the exponential.
    bool settling_shape_learned() const { return shape_learned_; }
    // How many earlier boots' settling profiles the shape was weighed on.
    int settling_profiles() const { return int(std::lround(shape_n_ / 3)); }
    // How far they stood beyond the exponential, as the largest normal
    // deviate over the runs of bins (the shape is taken above
    // settling_shape_sigmas); NaN until this boot's first still sample, or
    // with no profiles to weigh.
    double settling_shape_deviate() const { return shape_deviate_; }
    // The share of the shape's offset the sigma takes where it is not learned
    // (settling_shape_possible_sigmas); 0 where it is, or where it is ruled out.
    double settling_shape_possible() const { return shape_possible_; }
    // The detector's decision on the last sample (own_still: on this device's data alone).
    const StillDecision& last_decision() const { return last_decision_; }
    const StationarityDetector& detector() const { return detector_; }
    // Sample-time span of the last still block committed to the estimate (diagnostics, tests).
    std::pair<int64_t, int64_t> last_committed_span_ns() const { return last_span_; }

private:
    struct Block {
        Vec3 sum = Vec3::Zero();
        int n = 0;
        int64_t first_ns = 0, last_ns = 0;
        void clear() {
            sum.setZero();
            n = 0;
        }
    };
    void commit(const Block& b, int64_t t_ns);
    // One still sample into the current block; a full block commits the pending one.
    void add_still(const Vec3& gyro_rad_s, int64_t t_ns);
    void remember(const ImuSample& s);  // the recent samples, for a still onset
    // Mean of exp(-(t - t_on) / tau) over a block's span: the transient's weight in its mean.
    double transient_weight(const Block& b) const;
    void run_cnn();
    void apply_temperature_prior(double temp_c);
    void set_state(CalState s);
    // The last step of every change to the estimate: an implausible one (a
    // temperature extrapolated far, a prior or fusion gone wrong) is counted
    // in `rejected` and the last plausible estimate stands.
    void keep_plausible(int64_t t_ns);
    void learn_noise_terms();  // B and K from the Allan fit, those not told
    Vec3 learned_axes_rrw(const AllanFit& f, double pooled_rad_s_sqrt_s) const;
    // The estimate served at t_ns: the bias state plus what is left of the
    // transient, mixed with the still mean alone as far as the prior may be wrong.
    void serve(int64_t t_ns);
    // The prior's mixture (right, tail, wrong) served as one normal is
    // widened where its moments leave more than a normal's 1 % beyond 2.58
    // sigmas (mixture_sigma_99, model/estimators.h): the factor on its variance per
    // axis, measured once per committed block and held until the next.
    Vec3 prior_widen_ = Vec3::Ones();
    int64_t prior_widen_at_ns_ = -1;  // the t_update_ns_ it was measured at
    // measure: measures the factor into it instead of using prior_widen_.
    void served_at(int64_t t_ns, Vec3& bias, Vec3& sigma, bool with_held = true, Vec3* measure = nullptr) const;
    struct ShapeAt {
        double weight = 0;               // the offset served, in the shape's amplitudes (-)
        double spread_sq = 0;            // the amplitude's variance the neighbouring bin adds, in its units (-)
        double miss_sq = 0;              // the amplitude's square the neighbouring bin may add, in its units (-)
        double resid_var = 0;            // an offset new in the bin ((rad/s)^2)
        double neighbour_resid_var = 0;  // the neighbouring bin's, beyond the bin's own ((rad/s)^2)
        bool onset = false;              // the neighbouring bin is the next, and its offset the larger
        double share = 0;                // that the neighbouring bin's offset holds (-)
        double weight_here = 0, weight_neighbour = 0;  // the bin's and the neighbour's weights (-)
    };
    // Each takes the learned shape at t_ns (shape_now) and the transient's share then (transient_weight_at),
    // worked out once per sample served.
    // A learned shape's neighbouring bin's offset, where it is an onset due next or not ((rad/s)^2).
    Vec3 neighbour_var(const ShapeAt& at, double g, bool onset) const;
    // var with the neighbour's share added to it, as their mixture's 99 % point ((rad/s)^2).
    double neighbour_mixture_var(const ShapeAt& at, double g, int axis, double var, double added) const;
    // The filter's variance, floor, process noise and transient included.
    Vec3 filter_var_at(int64_t t_ns, const ShapeAt& at, double g) const;
    // exp(-(t - t_on) / tau): the transient's share left at t_ns (0 when not modelled).
    double transient_weight_at(int64_t t_ns, const ShapeAt& at) const;
    // The transient amplitude's prior variance ((rad/s)^2): the amplitude
    // assumed for any device (scaled to the noise in use), learned from the
    // device's own boots as far as they tell.
    double transient_prior_var(int axis) const;
    // transient_sigmas' amplitude at the noise in use, squared ((rad/s)^2).
    double assumed_transient_var() const;
    void note_transient();                      // this boot's own measure of it, into est_
    void note_own_bias();                       // this boot's own measure of its bias, into est_
    Vec3 transient_prior_used_ = Vec3::Zero();  // the transient prior this boot started from ((rad/s)^2)
    // Its variance now: the prior's until this boot's first block ((rad/s)^2).
    double transient_var(int axis) const;
    // The settling shape the device's boots taught: over their axes whose
    // profiles have every bin, the sums of the offsets' products per pair of
    // bins and of their noise variances per bin, and how many.
    int shape_bins_ = 0;
    double shape_bin_s_ = 0;  // their width (s)
    using BinMatrix = std::array<std::array<double, kMaxSettlingBins>, kMaxSettlingBins>;
    BinMatrix shape_dd_sum_{};
    std::array<double, kMaxSettlingBins> shape_v_sum_{};
    double shape_n_ = 0;
    bool shape_learned_ = false;
    double shape_deviate_ = NAN;
    double shape_possible_ = 0;  // the shape is not learned, but held at this share in the sigma (-)
    bool shape_chosen_ = false;  // at the first still sample, before the first block chooses again
    // Under it (or the one possible), per bin: the transient's weight (-), and the variance of the
    // offset the weight does not carry, new in each bin ((rad/s)^2).
    std::array<double, kMaxSettlingBins> shape_weight_{}, shape_resid_var_{};
    double shape_var_ = 0;                  // the amplitude's prior variance under it ((rad/s)^2)
    int settling_bin(double t_s) const;     // the bin of t_s after power-up; -1 past the last
    ShapeAt shape_at(double t_s) const;     // the learned shape t_s after power-up, near its neighbouring bins
    ShapeAt shape_now(int64_t t_ns) const;  // the same at t_ns; all zero when none is learned
    // The variance of the offset of a shape possible but not learned, at t_ns ((rad/s)^2).
    double possible_shape_var(int64_t t_ns) const;
    // var with that offset on the shape's share of boots ((rad/s)^2).
    double possible_shape_mixture_var(double var, double offset_var) const;
    // How much more of a learned shape's variance the sigma takes, for its
    // estimation from few boots (-); 0 without one.
    double learned_shape_extra_share() const;
    double resid_var(const Block& b) const;  // of the block's bin, by its middle
    // The residual offsets' share in the means weighed: sums of n^2 times the
    // residual variance over the blocks committed (still, early) and the last early one's.
    double still_resid_n2_ = 0, early_resid_n2_ = 0, last_early_resid_ = 0;
    // At the first still sample and again at the first block: the learned shape or the exponential.
    void choose_settling_shape();
    // Mean of the learned shape's weight over [t1_s, t2_s) after power-up (-).
    double shape_weight(double t1_s, double t2_s) const;
    // This boot's early still data per bin, for its profile.
    std::array<Vec3, kMaxSettlingBins> bin_sum_{};
    std::array<double, kMaxSettlingBins> bin_n_{};
    Vec3 settled_sum_ = Vec3::Zero();  // and after the last bin
    double settled_n_ = 0;
    void note_settling();  // this boot's profile, into est_

    CalibratorOptions opt_;
    double rate_hz_;
    Vec3 rrw_axes_ = Vec3::Zero();  // K in use per axis (rad/s/sqrt(s))
    Vec3 q2_;                       // process noise density per axis, squared ((rad/s)^2/s)
    void set_process_noise();       // q2_ from B and rrw_axes_
    StillAllanMeter allan_;
    bool b_told_ = false, b_learned_ = false, k_told_ = false, k_learned_ = false;
    StationarityDetector detector_;
    BiasPrior prior_;
    Vec3 bias_ = Vec3::Zero();  // the settled bias state; the served one adds the transient (rad/s)
    Vec3 P_;                    // bias variance per axis (rad/s)^2
    // Transient amplitude at t_on (rad/s), its variance and its covariance with the bias.
    Vec3 transient_ = Vec3::Zero(), P_transient_ = Vec3::Zero(), P_cross_ = Vec3::Zero();
    int64_t t_on_ns_ = 0;  // first sample: the latest the device can have powered on
    int64_t t_update_ns_ = 0;
    bool have_time_ = false;
    Block current_, pending_;
    CnnModel* cnn_ = nullptr;
    Vec3 est_prior_bias_ = Vec3::Zero(), est_prior_P_ = Vec3::Zero();
    // This boot's committed still data, against which the prior is weighed.
    Vec3 still_sum_ = Vec3::Zero();
    double still_n_ = 0, still_sample_var_ = 0;
    double still_transient_weight_ = 0;  // the transient's weight summed over those samples (-)
    int64_t first_commit_ns_ = 0;
    Vec3 prior_right_ = Vec3::Ones();  // per axis, the probability that the prior was right
    // A prior with a tail (BiasPrior::tail_probability): the filter starts
    // from its core; the tail is a third hypothesis beside right and wrong,
    // as wide as the core plus tail_excess_var_.
    Vec3 tail_probability_ = Vec3::Zero(), tail_excess_var_ = Vec3::Zero();
    Vec3 single_normal_excess_var_ = Vec3::Zero();  // the half-width's variance over the core's
    Vec3 prior_tail_ = Vec3::Zero();                // per axis, the probability that the tail held it
    void weigh_prior(int64_t t_ns);
    // How far the prior is still believed on an axis (its tail counted as a
    // wider one), with Pp its variance grown to now (-).
    double prior_believed(int axis, const Vec3& Pp) const;
    // This boot's committed still data before and after transient_settle_s.
    Vec3 early_sum_ = Vec3::Zero(), late_sum_ = Vec3::Zero();
    double early_n_ = 0, early_transient_weight_ = 0, late_n_ = 0;
    int64_t late_first_ns_ = 0;
    // The last early block committed: an offset still in progress shows
    // most in it. Its transient weight is summed over its samples (-).
    Vec3 last_early_sum_ = Vec3::Zero();
    double last_early_n_ = 0, last_early_transient_weight_ = 0;
    // The served estimate mixed with the settled data alone, as far as the
    // early data stand off from them.
    void mix_early_offset(int64_t t_ns, Vec3& bias, Vec3& var) const;
    void weigh_early_offset(int64_t t_ns);                  // per block: the mixture's weights and H1's estimate
    void weigh_offset_in_progress(int64_t t_ns, double p);  // the same before any settled data
    // Per axis, that the early data carry more (-), and the bias (rad/s) and
    // its variance ((rad/s)^2) if they do, as of the last block.
    Vec3 early_offset_w_ = Vec3::Zero(), early_offset_bias_ = Vec3::Zero(), early_offset_var_ = Vec3::Zero();
    double early_offset_probability_ = 0;   // learned in the constructor (-)
    double in_progress_probability_ = 0;    // likewise, offset_in_progress_probability's (-)
    Vec3 offset_prior_var_ = Vec3::Zero();  // an early offset's prior variance ((rad/s)^2)
    // What the process noise and the floor add to a variance since the first block ((rad/s)^2).
    Vec3 var_grown_since_first_block(int64_t t_ns) const;
    Vec3 flicker_var() const;
    double white_noise_rad_s() const;  // the detector's, with the margin (rad/s per sample)
    std::vector<Vec3> first_window_;   // raw samples of the committed blocks, up to calib_window_s
    size_t first_n_ = 0;
    std::vector<Vec3> block_raw_[2];  // raw samples of the current and pending block
    int cur_raw_ = 0;
    bool pending_valid_ = false;
    int block_n_;
    // The samples before the first still onset of a boot from rest that the
    // detector's passing windows covered: at the onset they join the first
    // block, so the detector's latency costs no power-up data (fixed ring,
    // no allocation per sample).
    std::vector<Vec3> recent_g_;
    std::vector<int64_t> recent_t_;
    size_t recent_head_ = 0, recent_n_ = 0;
    bool was_still_ = false;
    bool look_back_ = true;  // until a window sees motion, or a recalibration
    bool refining_ = false;
    bool calibration_done_ = false;
    BiasEstimate est_;
    Vec3 good_bias_ = Vec3::Zero(), good_P_ = Vec3::Zero();  // the last plausible estimate
    StillDecision last_decision_;
    bool changed_ = false;
    std::pair<int64_t, int64_t> last_span_{0, 0};
};

}  // namespace gyrod
