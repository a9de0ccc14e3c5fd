#include "model/lab/plot.h"

#include "model/lab/evaluation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

namespace gyrod {

std::string plot_color(const std::string& name, size_t index) {
    if (const EvalMethod* m = find_eval_method(name)) return std::string(m->color);
    static const std::map<std::string, std::string> axes = {{"x", "#d62728"}, {"y", "#2ca02c"}, {"z", "#1f77b4"}};
    static const char* cycle[] = {"#17becf", "#bcbd22", "#e377c2", "#7f7f7f"};
    const auto it = axes.find(name);
    return it != axes.end() ? it->second : cycle[index % 4];
}

namespace {
std::string fmt(const char* f, double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, f, v);
    return buf;
}

std::string escape(const std::string& s) {
    std::string out;
    for (char c : s) {
        if (c == '<')
            out += "&lt;";
        else if (c == '>')
            out += "&gt;";
        else if (c == '&')
            out += "&amp;";
        else
            out += c;
    }
    return out;
}

// One axis: data range to pixels, and its ticks.
struct Axis {
    bool log = false;
    double lo = 0, hi = 1;        // data units (already padded)
    double px_lo = 0, px_hi = 1;  // pixels (px_hi < px_lo for y)

    double map(double v) const {
        const double a = log ? std::log10(lo) : lo, b = log ? std::log10(hi) : hi;
        const double t = ((log ? std::log10(v) : v) - a) / (b - a);
        return px_lo + t * (px_hi - px_lo);
    }
    // Decades and their 2 and 5 on log axes; 1-2-5 steps on linear ones.
    std::vector<std::pair<double, bool>> ticks() const {  // value, labelled
        std::vector<std::pair<double, bool>> out;
        if (log) {
            // 1, 2 and 5 per decade; every digit where that leaves too few to read.
            for (const auto& mantissas :
                 {std::vector<double>{1, 2, 5}, std::vector<double>{1, 2, 3, 4, 5, 6, 7, 8, 9}}) {
                out.clear();
                for (int e = int(std::floor(std::log10(lo))); e <= int(std::ceil(std::log10(hi))); ++e)
                    for (double m : mantissas) {
                        const double v = m * std::pow(10.0, e);
                        if (v >= lo * 0.999 && v <= hi * 1.001) out.push_back({v, true});
                    }
                if (out.size() >= 4) break;
            }
            return out;
        }
        const double raw = (hi - lo) / 6;
        const double mag = std::pow(10.0, std::floor(std::log10(raw)));
        double step = mag;
        for (double m : {1.0, 2.0, 5.0, 10.0})
            if (m * mag >= raw) {
                step = m * mag;
                break;
            }
        for (double v = std::ceil(lo / step) * step; v <= hi + step * 1e-9; v += step)
            out.push_back({std::fabs(v) < step * 1e-9 ? 0.0 : v, true});
        return out;
    }
};

std::string tick_label(double v) {
    if (v == 0) return "0";
    const double a = std::fabs(v);
    if (a >= 1e4 || a < 1e-3) return fmt("%.0e", v);
    return fmt("%g", v);
}

// The data range of the points an axis shows, padded a little.
Axis range_of(const std::vector<double>& values, bool log) {
    Axis ax;
    ax.log = log;
    double lo = 1e300, hi = -1e300;
    for (double v : values)
        if (std::isfinite(v) && (!log || v > 0)) {
            lo = std::min(lo, v);
            hi = std::max(hi, v);
        }
    if (lo > hi) lo = hi = log ? 1 : 0;
    if (log) {
        if (hi / lo < 1.5) {
            lo /= 1.25;
            hi *= 1.25;
        }
        ax.lo = lo / 1.1;
        ax.hi = hi * 1.1;
    } else {
        const double pad = hi > lo ? (hi - lo) * 0.05 : std::max(1e-9, std::fabs(hi) * 0.1 + 1e-9);
        ax.lo = lo - pad;
        ax.hi = hi + pad;
    }
    return ax;
}

void polyline(std::string& out, const std::vector<std::pair<double, double>>& pts, const std::string& color,
              bool dashed, double width) {
    if (pts.size() < 2) return;
    out += "<polyline fill=\"none\" stroke=\"" + color + "\" stroke-width=\"" + fmt("%.1f", width) + "\"";
    if (dashed) out += " stroke-dasharray=\"7,4\"";
    out += " points=\"";
    for (const auto& [x, y] : pts) out += fmt("%.1f", x) + "," + fmt("%.1f", y) + " ";
    out += "\"/>\n";
}
}  // namespace

namespace {
// Where a panel sits on the page (px).
struct PanelBox {
    double left, plot_w, y0, y1;
};

void render_shade_and_grid(std::string& out, const PlotSpec& spec, const Axis& ax, const Axis& ay, const PanelBox& b,
                           bool label_x) {
    for (const auto& [a, c] : spec.shaded_x) {  // e.g. the still spans
        const double xa = ax.map(std::max(a, ax.lo)), xb = ax.map(std::min(c, ax.hi));
        if (xb > xa)
            out += "<rect class=\"shade\" x=\"" + fmt("%.1f", xa) + "\" y=\"" + fmt("%.1f", b.y0) + "\" width=\"" +
                   fmt("%.1f", xb - xa) + "\" height=\"" + fmt("%.1f", b.y1 - b.y0) + "\" fill=\"#e8e8e8\"/>\n";
    }
    for (const auto& [v, labelled] : ax.ticks()) {
        const double x = ax.map(v);
        out += "<line x1=\"" + fmt("%.1f", x) + "\" y1=\"" + fmt("%.1f", b.y0) + "\" x2=\"" + fmt("%.1f", x) +
               "\" y2=\"" + fmt("%.1f", b.y1) + "\" stroke=\"#dddddd\"/>\n";
        if (labelled && label_x)
            out += "<text class=\"xtick\" x=\"" + fmt("%.1f", x) + "\" y=\"" + fmt("%.1f", b.y1 + 18) +
                   "\" text-anchor=\"middle\">" + tick_label(v) + "</text>\n";
    }
    for (const auto& [v, labelled] : ay.ticks()) {
        const double y = ay.map(v);
        out += "<line x1=\"" + fmt("%.1f", b.left) + "\" y1=\"" + fmt("%.1f", y) + "\" x2=\"" +
               fmt("%.1f", b.left + b.plot_w) + "\" y2=\"" + fmt("%.1f", y) + "\" stroke=\"#dddddd\"/>\n";
        if (labelled)
            out += "<text class=\"ytick\" x=\"" + fmt("%.1f", b.left - 8) + "\" y=\"" + fmt("%.1f", y + 4) +
                   "\" text-anchor=\"end\">" + tick_label(v) + "</text>\n";
    }
}

// One series: its band (lo..hi) if it has one, its line, its markers.
void render_series(std::string& out, const PlotSeries& s, const std::string& color, const Axis& ax, const Axis& ay,
                   bool log_x, bool log_y) {
    if (s.lo.size() == s.x.size() && s.hi.size() == s.x.size() && !s.x.empty()) {
        std::string pts;
        for (size_t i = 0; i < s.x.size(); ++i)
            pts += fmt("%.1f", ax.map(s.x[i])) + "," + fmt("%.1f", ay.map(s.hi[i])) + " ";
        for (size_t i = s.x.size(); i-- > 0;)
            pts += fmt("%.1f", ax.map(s.x[i])) + "," + fmt("%.1f", ay.map(s.lo[i])) + " ";
        out += "<polygon class=\"band\" fill=\"" + color + "\" fill-opacity=\"0.18\" stroke=\"none\" points=\"" + pts +
               "\"/>\n";
    }
    std::vector<std::pair<double, double>> pts;
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i)
        if (std::isfinite(s.y[i]) && (!log_y || s.y[i] > 0) && (!log_x || s.x[i] > 0))
            pts.push_back({ax.map(s.x[i]), ay.map(s.y[i])});
    out += "<g class=\"series\" data-name=\"" + escape(s.name) + "\">\n";
    polyline(out, pts, color, s.dashed, 2.5);
    if (s.markers && pts.size() <= 40)  // markers where the points are few (a table's T values)
        for (const auto& [x, y] : pts)
            out += "<circle cx=\"" + fmt("%.1f", x) + "\" cy=\"" + fmt("%.1f", y) + "\" r=\"4\" fill=\"" + color +
                   "\"/>\n";
    out += "</g>\n";
}

// Axes (black), the y label and the legend.
void render_frame_and_legend(std::string& out, const PlotSpec& spec, const PlotPanel& panel, const PanelBox& b) {
    out += "<rect class=\"frame\" x=\"" + fmt("%.1f", b.left) + "\" y=\"" + fmt("%.1f", b.y0) + "\" width=\"" +
           fmt("%.1f", b.plot_w) + "\" height=\"" + fmt("%.1f", b.y1 - b.y0) +
           "\" fill=\"none\" stroke=\"#000000\" stroke-width=\"2\"/>\n";
    out += "<text class=\"ylabel\" transform=\"translate(22," + fmt("%.1f", (b.y0 + b.y1) / 2) +
           ") rotate(-90)\" text-anchor=\"middle\">" + escape(panel.y_label) + "</text>\n";
    double ly = b.y0 + 16;
    const double lx = b.left + b.plot_w + 16;
    for (size_t si = 0; si < panel.series.size(); ++si) {
        const PlotSeries& s = panel.series[si];
        const std::string color = s.color.empty() ? plot_color(s.name, si) : s.color;
        out += "<line x1=\"" + fmt("%.1f", lx) + "\" y1=\"" + fmt("%.1f", ly - 4) + "\" x2=\"" + fmt("%.1f", lx + 28) +
               "\" y2=\"" + fmt("%.1f", ly - 4) + "\" stroke=\"" + color + "\" stroke-width=\"2.5\"" +
               (s.dashed ? " stroke-dasharray=\"7,4\"" : "") + "/>\n";
        out += "<text x=\"" + fmt("%.1f", lx + 34) + "\" y=\"" + fmt("%.1f", ly) + "\">" + escape(s.name) + "</text>\n";
        ly += 20;
    }
    if (!spec.shaded_x.empty() && !spec.shaded_label.empty())
        out += "<rect x=\"" + fmt("%.1f", lx) + "\" y=\"" + fmt("%.1f", ly - 11) +
               "\" width=\"28\" height=\"12\" fill=\"#e8e8e8\" stroke=\"#bbbbbb\"/>\n<text x=\"" +
               fmt("%.1f", b.left + b.plot_w + 50) + "\" y=\"" + fmt("%.1f", ly) + "\">" + escape(spec.shaded_label) +
               "</text>\n";
}

void render_panel(std::string& out, const PlotSpec& spec, size_t pi, const Axis& ax, const PanelBox& b) {
    const PlotPanel& panel = spec.panels[pi];
    std::vector<double> ys;
    for (const auto& s : panel.series) {
        ys.insert(ys.end(), s.y.begin(), s.y.end());
        ys.insert(ys.end(), s.lo.begin(), s.lo.end());
        ys.insert(ys.end(), s.hi.begin(), s.hi.end());
    }
    Axis ay = range_of(ys, panel.log_y);
    ay.px_lo = b.y1;
    ay.px_hi = b.y0;
    out += "<g class=\"panel\">\n";
    render_shade_and_grid(out, spec, ax, ay, b, pi + 1 == spec.panels.size());
    // Bands, then lines, clipped to the panel.
    out += "<clipPath id=\"clip" + std::to_string(pi) + "\"><rect x=\"" + fmt("%.1f", b.left) + "\" y=\"" +
           fmt("%.1f", b.y0) + "\" width=\"" + fmt("%.1f", b.plot_w) + "\" height=\"" + fmt("%.1f", b.y1 - b.y0) +
           "\"/></clipPath>\n<g clip-path=\"url(#clip" + std::to_string(pi) + ")\">\n";
    for (size_t si = 0; si < panel.series.size(); ++si) {
        const PlotSeries& s = panel.series[si];
        render_series(out, s, s.color.empty() ? plot_color(s.name, si) : s.color, ax, ay, spec.log_x, panel.log_y);
    }
    out += "</g>\n";
    render_frame_and_legend(out, spec, panel, b);
    out += "</g>\n";
}
}  // namespace

std::string render_svg(const PlotSpec& spec) {
    const double left = 90, right = 215, top = 50, bottom = 60, gap = 40;
    const double plot_w = spec.width_px - left - right;
    const size_t panels = std::max<size_t>(1, spec.panels.size());
    const double height = top + bottom + double(panels) * spec.panel_height_px + double(panels - 1) * gap;
    std::vector<double> xs;
    for (const auto& p : spec.panels)
        for (const auto& s : p.series) xs.insert(xs.end(), s.x.begin(), s.x.end());
    Axis ax = range_of(xs, spec.log_x);
    ax.px_lo = left;
    ax.px_hi = left + plot_w;

    std::string out = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + fmt("%.0f", double(spec.width_px)) +
                      "\" height=\"" + fmt("%.0f", height) + "\" font-family=\"sans-serif\" font-size=\"13\">\n";
    out += "<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n";
    out += "<text x=\"" + fmt("%.0f", left + plot_w / 2) + "\" y=\"28\" text-anchor=\"middle\" font-size=\"16\">" +
           escape(spec.title) + "</text>\n";
    for (size_t pi = 0; pi < spec.panels.size(); ++pi) {
        const double y0 = top + double(pi) * (spec.panel_height_px + gap);
        render_panel(out, spec, pi, ax, {left, plot_w, y0, y0 + spec.panel_height_px});
    }
    out += "<text class=\"xlabel\" x=\"" + fmt("%.0f", left + plot_w / 2) + "\" y=\"" + fmt("%.0f", height - 15) +
           "\" text-anchor=\"middle\">" + escape(spec.x_label) + "</text>\n";
    out += "</svg>\n";
    return out;
}

}  // namespace gyrod
