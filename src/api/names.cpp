// The closed sets of the public API (<vecset/vecset.h>): one spelling each, parsed back with an
// error that names the field and the choices; the library's version; shell quoting.
#include <cstdlib>

#include "api/convert.h"
#include "core/error.h"
#include "core/fs.h"

namespace vecset {
namespace {

// The name of `value` among `values` (same order as `names`), or a kUsage error naming `what`.
template <typename T, size_t N>
T parse_name(const std::string& name, const std::string& what, const T (&values)[N],
             const char* (*to_text)(T)) {
  std::string choices;
  for (size_t i = 0; i < N; ++i) {
    if (name == to_text(values[i])) return values[i];
    choices += str(i == 0 ? "" : i + 1 == N ? " or " : ", ", to_text(values[i]));
  }
  fail(ErrorCode::kUsage, what, ": '", name, "' is not one of ", choices);
}

constexpr Preset kPresets[] = {Preset::kOfficial, Preset::kPaper};
constexpr Frame kFrames[] = {Frame::kAuto, Frame::kBench, Frame::kNormalize, Frame::kModel};
constexpr Dtype kDtypes[] = {Dtype::kFp32, Dtype::kFp16, Dtype::kBf16, Dtype::kAuto};
constexpr RenderPass kPasses[] = {RenderPass::kColor, RenderPass::kNormal, RenderPass::kDepth,
                                  RenderPass::kMask,  RenderPass::kFace,   RenderPass::kView};
constexpr ChangeDetection kDetections[] = {ChangeDetection::kDistance, ChangeDetection::kRender};
constexpr Schedule kSchedules[] = {Schedule::kPreset, Schedule::kFast, Schedule::kFaster};
constexpr Projection kProjections[] = {Projection::kModel, Projection::kPerspective,
                                       Projection::kOrthographic};

}  // namespace

std::string version() {
  return VECSET_VERSION_STRING;
}

CameraLimits camera_limits() {
  return {};
}

const char* to_string(Preset p) {
  return edit::preset_name(api::to_internal(p));
}
const char* to_string(Schedule s) {
  switch (s) {
    case Schedule::kPreset:
      return "preset";
    case Schedule::kFast:
      return "fast";
    case Schedule::kFaster:
      return "faster";
  }
  return "preset";
}
const char* to_string(Frame f) {
  return sampling::frame_mode_name(api::to_internal(f));
}
const char* to_string(Dtype d) {
  switch (d) {
    case Dtype::kFp32:
      return "fp32";
    case Dtype::kFp16:
      return "fp16";
    case Dtype::kBf16:
      return "bf16";
    case Dtype::kAuto:
      return "auto";
  }
  return "fp32";
}
Dtype resolve_dtype(Dtype dtype, const Device& device) {
  if (dtype != Dtype::kAuto) return dtype;
  const torch::Device d = device.kind == Device::kCpu ? torch::Device(torch::kCPU)
                                                      : torch::Device(torch::kCUDA, device.index);
  return sampling::auto_dtype(d) == torch::kBFloat16 ? Dtype::kBf16 : Dtype::kFp32;
}
std::string to_string(const Device& d) {
  return d.kind == Device::kCpu ? std::string("cpu") : str("cuda:", d.index);
}
const char* to_string(RenderPass p) {
  switch (p) {
    case RenderPass::kColor:
      return "color";
    case RenderPass::kNormal:
      return "normal";
    case RenderPass::kDepth:
      return "depth";
    case RenderPass::kMask:
      return "mask";
    case RenderPass::kFace:
      return "face";
    case RenderPass::kView:
      return "view";
  }
  return "color";
}
const char* to_string(ChangeDetection d) {
  return d == ChangeDetection::kRender ? "render" : "distance";
}
const char* to_string(Projection p) {
  switch (p) {
    case Projection::kModel:
      return "model";
    case Projection::kPerspective:
      return "perspective";
    case Projection::kOrthographic:
      return "orthographic";
  }
  return "model";
}

Preset parse_preset(const std::string& name, const std::string& what) {
  return parse_name<Preset>(name, what, kPresets, to_string);
}
Schedule parse_schedule(const std::string& name, const std::string& what) {
  return parse_name<Schedule>(name, what, kSchedules, to_string);
}
std::map<std::string, double> schedule_params(Schedule s) {
  // The rows of docs/benchmarks.md's table "Fewer steps: what each schedule costs".
  switch (s) {
    case Schedule::kPreset:
      return {};
    case Schedule::kFast:
      return {{"seeding-steps", 20}, {"gating-steps", 20}, {"steps", 25}};
    case Schedule::kFaster:
      return {{"seeding-steps", 10}, {"gating-steps", 10}, {"steps", 15}};
  }
  return {};
}
Frame parse_frame(const std::string& name, const std::string& what) {
  return parse_name<Frame>(name, what, kFrames, to_string);
}
Dtype parse_dtype(const std::string& name, const std::string& what) {
  return parse_name<Dtype>(name, what, kDtypes, to_string);
}
RenderPass parse_render_pass(const std::string& name, const std::string& what) {
  return parse_name<RenderPass>(name, what, kPasses, to_string);
}
ChangeDetection parse_change_detection(const std::string& name, const std::string& what) {
  return parse_name<ChangeDetection>(name, what, kDetections, to_string);
}
Projection parse_projection(const std::string& name, const std::string& what) {
  return parse_name<Projection>(name, what, kProjections, to_string);
}

Device parse_device(const std::string& name, const std::string& what) {
  Device d;
  if (name == "cpu") return d;
  d.kind = Device::kCuda;
  if (name == "cuda") return d;
  const std::string prefix = "cuda:";
  const std::string index =
      name.size() > prefix.size() && name.compare(0, prefix.size(), prefix) == 0
          ? name.substr(prefix.size())
          : std::string();
  VECSET_CHECK(!index.empty() && index.size() <= 3 &&
                   index.find_first_not_of("0123456789") == std::string::npos,
               ErrorCode::kUsage, what, ": '", name, "' is not one of cpu, cuda or cuda:N");
  d.index = std::atoi(index.c_str());
  return d;
}

std::string shell_quote(const std::string& word) {
  return fs::shell_quote(word);
}

namespace api {

sampling::FrameMode to_internal(Frame f) {
  switch (f) {
    case Frame::kAuto:
      return sampling::FrameMode::kAuto;
    case Frame::kBench:
      return sampling::FrameMode::kBench;
    case Frame::kNormalize:
      return sampling::FrameMode::kNormalize;
    case Frame::kModel:
      return sampling::FrameMode::kModel;
  }
  return sampling::FrameMode::kAuto;
}
edit::Preset to_internal(Preset p) {
  return p == Preset::kPaper ? edit::Preset::kPaper : edit::Preset::kOfficial;
}
torch::Device to_internal(const Device& d) {
  return sampling::parse_device(to_string(d));
}
torch::ScalarType to_internal(Dtype d, const Device& device) {
  return sampling::parse_dtype(to_string(resolve_dtype(d, device)));
}

}  // namespace api
}  // namespace vecset
