// Figures for people: line charts as SVG (log or linear axes), one or more
// panels sharing the x axis, with bands (value +/- sigma) and shaded x spans.
// Plain text out; no I/O here. The colours are fixed per name, so a method
// has the same colour in every figure.
#pragma once
#include <string>
#include <vector>

namespace gyrod {

struct PlotSeries {
    std::string name;            // in the legend
    std::vector<double> x, y;    // same length; points with y <= 0 are left out on log axes
    std::vector<double> lo, hi;  // optional band around y (same length), e.g. +/- 1 sigma
    std::string color;           // "" = plot_color(name)
    bool dashed = false;
    bool markers = true;  // a dot per point, where there are few
};

struct PlotPanel {
    std::string y_label;
    bool log_y = false;
    std::vector<PlotSeries> series;
};

struct PlotSpec {
    std::string title, x_label;
    bool log_x = false;
    std::vector<PlotPanel> panels;                    // stacked, top to bottom
    std::vector<std::pair<double, double>> shaded_x;  // x spans shaded in every panel
    std::string shaded_label;                         // the legend entry of the shading
    int width_px = 860, panel_height_px = 420;
};

// A colour per method name (mean, median, huber, kalman, cnn, fused, x, y, z), else by index.
std::string plot_color(const std::string& name, size_t index = 0);

std::string render_svg(const PlotSpec& spec);

}  // namespace gyrod
