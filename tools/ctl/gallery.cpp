#include "gallery.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <ctime>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "framescope/base/durable_file.h"
#include "framescope/base/human_format.h"
#include "framescope/store/store_view.h"

namespace framescope::ctl {
namespace {

std::string Html(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string LocalTime(std::int64_t unix_ms) {
  const std::time_t t = static_cast<std::time_t>(unix_ms / 1000);
  std::tm tm{};
  localtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%d %H:%M:%S", &tm);
  return b;
}

// COCO's names for the classes the detector labels most.
std::string ClassName(std::int64_t id) {
  switch (id) {
    case 0:
      return "person";
    case 1:
      return "bicycle";
    case 2:
      return "car";
    case 3:
      return "motorcycle";
    case 5:
      return "bus";
    case 7:
      return "truck";
    default:
      return "class " + std::to_string(id);
  }
}

Status MakeDir(const std::string& dir) {
  if (::mkdir(dir.c_str(), 0755) != 0 && errno != EEXIST)
    return ErrnoStatus("gallery: cannot create '" + dir + "'", errno);
  return Status::Ok();
}

// Value over time, newest frames only: an SVG scatter, coloured by state.
std::string ValuePlot(const std::vector<store::ViewedFrame>& frames) {
  constexpr double kW = 900, kH = 220, kPad = 40;
  std::int64_t t0 = frames.back().record.captured_at_ms, t1 = frames.front().record.captured_at_ms;
  double v0 = frames.front().record.value, v1 = v0;
  for (const auto& f : frames) {
    v0 = std::min(v0, f.record.value);
    v1 = std::max(v1, f.record.value);
    t0 = std::min(t0, f.record.captured_at_ms);
    t1 = std::max(t1, f.record.captured_at_ms);
  }
  const double dt = t1 > t0 ? static_cast<double>(t1 - t0) : 1, dv = v1 > v0 ? v1 - v0 : 1;
  std::string svg = "<svg class=\"plot\" viewBox=\"0 0 " + FormatFixed(kW, 0) + " " +
                    FormatFixed(kH, 0) + "\" role=\"img\" aria-label=\"value over time\">\n";
  svg += "<line x1=\"" + FormatFixed(kPad, 0) + "\" y1=\"" + FormatFixed(kH - kPad, 0) +
         "\" x2=\"" + FormatFixed(kW - 10, 0) + "\" y2=\"" + FormatFixed(kH - kPad, 0) +
         "\" class=\"axis\"/>\n";
  svg += "<line x1=\"" + FormatFixed(kPad, 0) + "\" y1=\"10\" x2=\"" + FormatFixed(kPad, 0) +
         "\" y2=\"" + FormatFixed(kH - kPad, 0) + "\" class=\"axis\"/>\n";
  svg += "<text x=\"4\" y=\"16\">" + FormatFixed(v1, 3) + "</text><text x=\"4\" y=\"" +
         FormatFixed(kH - kPad, 0) + "\">" + FormatFixed(v0, 3) + "</text>\n";
  svg += "<text x=\"" + FormatFixed(kPad, 0) + "\" y=\"" + FormatFixed(kH - 12, 0) + "\">" +
         Html(LocalTime(t0)) + "</text><text x=\"" + FormatFixed(kW - 170, 0) + "\" y=\"" +
         FormatFixed(kH - 12, 0) + "\">" + Html(LocalTime(t1)) + "</text>\n";
  for (const auto& f : frames) {
    const double x =
        kPad + (kW - kPad - 20) * static_cast<double>(f.record.captured_at_ms - t0) / dt;
    const double y = 10 + (kH - kPad - 20) * (v1 - f.record.value) / dv;
    svg += "<circle cx=\"" + FormatFixed(x, 1) + "\" cy=\"" + FormatFixed(y, 1) +
           "\" r=\"3\" class=\"" + Html(store::FrameStateName(f.state)) + "\"><title>#" +
           std::to_string(f.id) + " value " + FormatFixed(f.record.value, 4) +
           "</title></circle>\n";
  }
  return svg + "</svg>\n";
}

}  // namespace

Result<GallerySummary> WriteGallery(const GalleryOptions& o) {
  FS_ASSIGN_OR_RETURN(auto view, store::StoreView::Open(o.store_dir));
  auto frames = (view)->Newest(o.frames);
  if (!frames.ok()) return frames.status();
  FS_RETURN_IF_ERROR(MakeDir(o.out_dir));
  FS_RETURN_IF_ERROR(MakeDir(o.out_dir + "/thumbs"));
  GallerySummary summary;
  std::string cards;
  for (const auto& f : *frames) {
    ++summary.frames;
    summary.labelled += f.state == store::FrameState::kLabeled;
    const cv::Mat image = cv::imread(f.jpeg_path, cv::IMREAD_COLOR);
    std::string picture;
    if (image.empty()) {
      ++summary.unreadable;
      picture = "<div class=\"missing\">JPEG unreadable: " + Html(f.jpeg_path) + "</div>";
    } else {
      const double scale = static_cast<double>(o.thumbnail_width) / image.cols;
      cv::Mat thumb;
      cv::resize(image, thumb, cv::Size(o.thumbnail_width, std::max(1, int(image.rows * scale))), 0,
                 0, cv::INTER_AREA);
      const std::string name = "thumbs/" + std::to_string(f.id) + ".jpg";
      if (!cv::imwrite(o.out_dir + "/" + name, thumb, {cv::IMWRITE_JPEG_QUALITY, 85}))
        return IoError("gallery: cannot write '" + o.out_dir + "/" + name + "'");
      // The boxes in the original image's pixels: an SVG over the
      // thumbnail with the original's coordinates scales them for free.
      picture = "<div class=\"thumb\"><img src=\"" + name + "\" width=\"" +
                std::to_string(thumb.cols) + "\" height=\"" + std::to_string(thumb.rows) +
                "\" alt=\"frame " + std::to_string(f.id) + "\"><svg viewBox=\"0 0 " +
                std::to_string(image.cols) + " " + std::to_string(image.rows) +
                "\" preserveAspectRatio=\"none\">";
      for (const auto& l : f.labels)
        picture += "<rect class=\"c" + std::to_string(l.class_id) + "\" x=\"" +
                   FormatFixed(l.x1, 1) + "\" y=\"" + FormatFixed(l.y1, 1) + "\" width=\"" +
                   FormatFixed(l.x2 - l.x1, 1) + "\" height=\"" + FormatFixed(l.y2 - l.y1, 1) +
                   "\"><title>" + Html(ClassName(l.class_id)) + " " + FormatFixed(l.score, 2) +
                   "</title></rect>";
      picture += "</svg></div>";
    }
    cards += "<figure class=\"frame " + Html(store::FrameStateName(f.state)) + "\" data-id=\"" +
             std::to_string(f.id) + "\">" + picture + "<figcaption><b>#" + std::to_string(f.id) +
             "</b> seq " + std::to_string(f.record.seq) + " &middot; value " +
             FormatFixed(f.record.value, 4) + " &middot; <span class=\"state\">" +
             Html(store::FrameStateName(f.state)) + "</span> &middot; " +
             std::to_string(f.labels.size()) + " boxes<br>" +
             Html(LocalTime(f.record.captured_at_ms)) + " &middot; " +
             std::to_string(f.jpeg_bytes / 1024) + " KiB</figcaption></figure>\n";
  }
  std::string page =
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n"
      "<title>FrameScope: what was sent</title>\n<style>\n"
      "body{font:14px/1.4 sans-serif;margin:1.5em;color:#222}\n"
      ".grid{display:flex;flex-wrap:wrap;gap:12px}\n"
      "figure.frame{margin:0;width:" +
      std::to_string(o.thumbnail_width) +
      "px}\n.thumb{position:relative;line-height:0}\n"
      ".thumb img{display:block;width:100%;height:auto}\n"
      ".thumb svg{position:absolute;left:0;top:0;width:100%;height:100%}\n"
      "rect{fill:none;stroke:#ff0;stroke-width:3}\nrect.c0{stroke:#0f0}\nrect.c2{stroke:#0af}\n"
      ".missing{background:#eee;padding:2em 1em;line-height:1.4}\n"
      ".plot{width:100%;max-width:900px;border:1px solid #ccc}\n.plot text{font-size:11px}\n"
      ".axis{stroke:#888}\ncircle.labeled{fill:#2a2}\ncircle.pending,circle.uploading"
      "{fill:#e90}\ncircle.failed{fill:#c22}\nfigure.failed .state{color:#c22}\n"
      "</style></head>\n<body>\n<h1>What this vehicle chose to send</h1>\n<p id=\"summary\">"
      "The newest " +
      std::to_string(summary.frames) + " selected frames of <code>" + Html(o.store_dir) +
      "</code>: " + std::to_string(summary.labelled) +
      " labelled; boxes are the oracle's labels (green person, blue car).</p>\n";
  if (!frames->empty()) page += "<h2>Value over time</h2>\n" + ValuePlot(*frames);
  page += "<h2>Frames, newest first</h2>\n<div class=\"grid\">\n" + cards +
          "</div>\n<script>\n"
          "// How many thumbnails decoded, and a console error for each that did\n"
          "// not (a thumbnail removed since, a browser that cannot read it).\n"
          "window.addEventListener('load', () => {\n"
          "  const images = [...document.images];\n"
          "  const ok = images.filter(i => i.complete && i.naturalWidth > 0);\n"
          "  for (const i of images)\n"
          "    if (!ok.includes(i)) console.error('thumbnail did not load: ' + i.src);\n"
          "  document.body.dataset.thumbnailsLoaded = String(ok.length);\n"
          "});\n</script>\n</body></html>\n";
  // 0644: a browser or web server of another user may read the page.
  if (Status s = WriteFileDurably(o.out_dir + "/index.html", page, FileAccess::kWorldReadable);
      !s.ok())
    return s.WithContext("gallery");
  return summary;
}

}  // namespace framescope::ctl
