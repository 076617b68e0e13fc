#pragma once
// The runner's side of the operator view (app/service/web): after each pass
// it hands the web threads one plain snapshot (a pointer swap), a copy of the
// frame pair while a page watches, and the frames worth a look later to the
// image log. Nothing here is in a frame's latency: it runs after the
// registers are written, and a page or a disk that cannot keep up costs the
// page or the log, never the loop.
#include "tdh/plc/register_image.hpp"
#include "tdh/plc/register_map.hpp"
#include "tdh/service/cycle.hpp"
#include "tdh/service/frame_source.hpp"
#include "tdh/web/snapshot.hpp"
#include "tdh/web/web_service.hpp"

#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace tdh::service {

// What the loop found in one frame, for the page and the image log.
struct FrameFindings {
  bool calibration = false, leds_ok = false;
  bool located = false, found = false;
  bool weak = false;  // refused as too weakly supported (PipeObservation::weak)
  std::string why;
  vision::Vec3 grab_m = vision::Vec3::Zero(), axis_dir = vision::Vec3::UnitZ();
  double quality = 0.0;
  bool joints_ok = false;
  vision::Joints joints;
  double epipolar_px = NAN;
  std::vector<vision::Vec2> leds_left_px, leds_right_px;
  int leds_expected = 0;
  double plane_height_m = 0.0;
  double pipe_diameter_m = 0.0;  // the job's pipe size the locator looked for
  std::array<std::vector<vision::Vec2>, 2> edges_left, edges_right;
  std::vector<vision::Vec3> stands_m;
  bool marker_ok = false;
  vision::Vec2 marker_left_px = vision::Vec2::Zero(), marker_right_px = vision::Vec2::Zero();
};
FrameFindings findings_of(const FrameTask& task, const FrameInput& f);

class WebFeed {
 public:
  WebFeed(const web::WebConfig& cfg, const plc::RegisterImage& image, std::shared_ptr<const plc::RegisterMap> map);
  ~WebFeed();

  void start();  // the page's server; a failure is logged and the box runs without the page
  void stop();

  // After every pass. `frame` and `findings` only when the pass had a new pair.
  void after_pass(const CycleOutput& out, const Cycle& cycle, const StereoFrame* frame,
                  const FrameFindings* findings, double ready_to_snapshot_s, double capture_to_snapshot_s);

 private:
  std::string fault_name(int code) const;
  std::string result_json(const std::string& reason, const FrameFindings& i, std::uint64_t frame_id,
                          double capture_s) const;
  void hand_frame(const StereoFrame& f, const FrameFindings& i, double t);
  void log_images(const StereoFrame& f, const FrameFindings& i, double t);
  void on_fault_entry(int code);
  void offer_images(const std::string& reason, const StereoFrame& f, const FrameFindings& i);

  web::WebConfig cfg_;
  std::shared_ptr<const plc::RegisterMap> map_;
  std::unique_ptr<web::ImageLog> image_log_;  // before web_, which lists it: destroyed after it
  std::unique_ptr<web::WebService> web_;
  web::LoopCounters counters_;
  std::shared_ptr<const vision::StereoModel> model_shared_;
  Eigen::Matrix3d fundamental_ = Eigen::Matrix3d::Zero();  // of model_shared_, for the LEDs' epipolar residual
  std::shared_ptr<const web::CalibrationErrorMap> error_map_;
  vision::CalibrationState last_calib_state_ = vision::CalibrationState::idle;
  void remember_stands(const std::vector<vision::Vec3>& seen, double t);
  std::vector<web::StandSeen> stands_seen_;
  std::shared_ptr<const std::vector<web::StandSeen>> stands_shared_;
  double stands_published_s_ = -1e9;
  bool first_pass_ = true;
  // The pair buffers of frames the page no longer holds, for the next
  // frames handed over (a WebFrame's deleter returns its buffer here, on
  // whichever thread drops it last): the loop copies into memory it already
  // has instead of mapping, faulting in and unmapping 0.6 MB a frame.
  struct BufferPool {
    std::mutex mutex;
    std::vector<cv::Mat> free;
  };
  std::shared_ptr<BufferPool> buffers_ = std::make_shared<BufferPool>();
  std::shared_ptr<const web::WebFrame> web_frame_;
  std::shared_ptr<const web::WebSnapshot> last_snap_;
  std::uint64_t seq_ = 0;
  int last_fault_ = 0;
  FrameFindings preroll_info_;
  StereoFrame preroll_;
  int fault_frames_left_ = 0, fault_logged_ = 0;
};

}  // namespace tdh::service
