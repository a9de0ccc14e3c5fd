#include "model/lab/figures.h"

#include <algorithm>

namespace gyrod {

PlotSpec rmse_figure(const EvalResult& single, const EvalResult* array, size_t array_members,
                     const std::vector<std::string>& methods, const std::vector<double>& windows_s,
                     const std::string& title) {
    PlotSpec spec;
    spec.title = title;
    spec.x_label = "calibration window T [s]";
    spec.log_x = true;
    spec.panels.resize(2);
    spec.panels[0].y_label = "bias RMSE [mrad/s]";
    spec.panels[1].y_label = "heading drift over the next 60 s [deg]";
    spec.panels[0].log_y = spec.panels[1].log_y = true;
    const auto add = [&](const EvalResult& res, const std::string& suffix, bool dashed) {
        const auto proto = res.protocols.find("all");
        if (proto == res.protocols.end()) return;
        for (const auto& m : methods) {
            const auto by_t = proto->second.find(m);
            if (by_t == proto->second.end()) continue;
            PlotSeries rmse, drift;
            rmse.name = drift.name = m + suffix;
            rmse.color = drift.color = plot_color(m);
            rmse.dashed = drift.dashed = dashed;
            for (double t : windows_s) {
                const auto c = by_t->second.find(window_key(t));
                if (c == by_t->second.end()) continue;
                rmse.x.push_back(t);
                rmse.y.push_back(c->second.rmse_mrad_s);
                if (c->second.drift_deg) {
                    drift.x.push_back(t);
                    drift.y.push_back(*c->second.drift_deg);
                }
            }
            spec.panels[0].series.push_back(std::move(rmse));
            if (!drift.x.empty()) spec.panels[1].series.push_back(std::move(drift));
        }
    };
    add(single, array ? " (one IMU)" : "", false);
    if (array) add(*array, " (array of " + std::to_string(array_members) + ")", true);
    if (spec.panels[1].series.empty()) spec.panels.pop_back();
    return spec;
}

CalibrationTrace trace_calibration(const std::vector<ImuSample>& samples, double rate_hz,
                                   const CalibratorOptions& options, CnnModel* cnn) {
    CalibrationTrace tr;
    if (samples.empty()) return tr;
    Calibrator cal(options, rate_hz, BiasPrior{}, cnn);
    const int64_t t0 = samples.front().t_ns;
    for (const ImuSample& s : samples) {
        cal.update(s);
        const BiasEstimate& e = cal.estimate();
        tr.t_s.push_back(double(s.t_ns - t0) * 1e-9);
        tr.bias_rad_s.push_back(e.bias_rad_s);
        tr.sigma_rad_s.push_back(cal.sigma_at(s.t_ns));
        tr.still.push_back(e.still);
        tr.estimated.push_back(e.method != BiasMethod::None);
    }
    return tr;
}

PlotSpec convergence_figure(const CalibrationTrace& tr, const std::optional<Vec3>& label, const std::string& title,
                            size_t max_points) {
    PlotSpec spec;
    spec.title = title;
    spec.x_label = "time since power-up [s]";
    spec.panel_height_px = 230;
    spec.shaded_label = "still";
    // Still spans, from the detector's decisions.
    for (size_t i = 0; i < tr.still.size();) {
        if (!tr.still[i]) {
            ++i;
            continue;
        }
        size_t j = i;
        while (j + 1 < tr.still.size() && tr.still[j + 1]) ++j;
        spec.shaded_x.push_back({tr.t_s[i], tr.t_s[j]});
        i = j + 1;
    }
    const size_t step = std::max<size_t>(1, tr.t_s.size() / std::max<size_t>(1, max_points));
    const char* axes[] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a) {
        PlotPanel panel;
        panel.y_label = std::string("bias ") + axes[a] + " [mrad/s]";
        PlotSeries served;
        served.name = std::string("served ") + axes[a] + " +/- sigma";
        served.color = plot_color(axes[a]);
        for (size_t i = 0; i < tr.t_s.size(); i += step) {
            // Before the first estimate gyrod serves the prior (here none: zero, and a huge sigma).
            if (!tr.estimated[i]) continue;
            const double b = tr.bias_rad_s[i][a] * 1e3, s = tr.sigma_rad_s[i][a] * 1e3;
            served.x.push_back(tr.t_s[i]);
            served.y.push_back(b);
            served.lo.push_back(b - s);
            served.hi.push_back(b + s);
        }
        panel.series.push_back(std::move(served));
        if (label && !tr.t_s.empty()) {
            PlotSeries l;
            l.name = "mean of the still part";
            l.color = "#555555";
            l.dashed = true;
            l.markers = false;
            l.x = {tr.t_s.front(), tr.t_s.back()};
            l.y = {(*label)[a] * 1e3, (*label)[a] * 1e3};
            panel.series.push_back(std::move(l));
        }
        spec.panels.push_back(std::move(panel));
    }
    return spec;
}

}  // namespace gyrod
