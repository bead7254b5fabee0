#include "v4l2_device.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstring>

namespace framescope::hal {
namespace {
// An ioctl interrupted this many times in a row is reported, not retried
// forever: the capture thread must keep beating.
constexpr int kMaxEintr = 8;

std::string Dims(cv::Size s) {
  return std::to_string(s.width) + "x" + std::to_string(s.height);
}
}  // namespace

int V4l2Device::Ioctl(unsigned long request, void* arg) {
  for (int i = 0;; ++i) {
    int r = ::ioctl(fd_.get(), request, arg);
    if (r != -1 || errno != EINTR || i + 1 >= kMaxEintr) return r;
  }
}

Result<std::unique_ptr<V4l2Device>> V4l2Device::Open(const std::string& path,
                                                     const config::CameraConfig& config) {
  const std::string what = "camera.source: v4l2:" + path;
  // Non-blocking: Dequeue waits in poll with a bound, never in the driver.
  UniqueFd fd(::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
  if (!fd.valid()) {
    const int e = errno;
    if (e == EACCES)
      return PermissionDenied(what + ": permission denied (the daemon's user needs group video)");
    if (e == ENOENT) return NotFound(what + ": no such device");
    return ErrnoStatus(what + ": cannot open", e);
  }
  struct stat st;
  if (::fstat(fd.get(), &st) != 0) return ErrnoStatus(what + ": fstat", errno);
  if (!S_ISCHR(st.st_mode)) return InvalidArgument(what + ": not a character device");
  std::unique_ptr<V4l2Device> dev(new V4l2Device(path, std::move(fd)));

  v4l2_capability cap{};
  if (dev->Ioctl(VIDIOC_QUERYCAP, &cap) != 0) {
    if (errno == ENOTTY) return InvalidArgument(what + ": not a V4L2 device");
    return ErrnoStatus(what + ": VIDIOC_QUERYCAP", errno);
  }
  // device_caps describe this node; capabilities the whole physical device.
  const std::uint32_t caps =
      cap.capabilities & V4L2_CAP_DEVICE_CAPS ? cap.device_caps : cap.capabilities;
  dev->granted_.driver = reinterpret_cast<const char*>(cap.driver);
  dev->granted_.card = reinterpret_cast<const char*>(cap.card);
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    if (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE)
      return InvalidArgument(what + " (" + dev->granted_.card +
                             "): multi-planar capture is not supported");
    return InvalidArgument(what + " (" + dev->granted_.card +
                           "): not a video capture device (an output, radio or metadata node?)");
  }
  if (!(caps & V4L2_CAP_STREAMING))
    return InvalidArgument(what + " (" + dev->granted_.card + "): no streaming I/O");
  FS_RETURN_IF_ERROR(dev->Negotiate(config).WithContext(what));
  FS_RETURN_IF_ERROR(
      dev->MapAndStream(static_cast<std::uint32_t>(config.buffers)).WithContext(what));
  return dev;
}

Status V4l2Device::Negotiate(const config::CameraConfig& config) {
  std::vector<std::uint32_t> offered;
  for (std::uint32_t i = 0; i < 64; ++i) {
    v4l2_fmtdesc d{};
    d.index = i;
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Ioctl(VIDIOC_ENUM_FMT, &d) != 0) break;  // EINVAL ends the list
    offered.push_back(d.pixelformat);
  }
  FS_ASSIGN_OR_RETURN(auto format, ChooseFormat(config.format, offered, granted_.card));

  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (Ioctl(VIDIOC_G_FMT, &f) != 0) return ErrnoStatus("VIDIOC_G_FMT", errno);
  f.fmt.pix.pixelformat = FourCc(format);
  if (config.width > 0) f.fmt.pix.width = static_cast<std::uint32_t>(config.width);
  if (config.height > 0) f.fmt.pix.height = static_cast<std::uint32_t>(config.height);
  f.fmt.pix.field = V4L2_FIELD_NONE;  // progressive; the driver may say otherwise
  f.fmt.pix.bytesperline = 0;         // the driver's choice
  if (Ioctl(VIDIOC_S_FMT, &f) != 0) return ErrnoStatus("VIDIOC_S_FMT", errno);
  if (f.fmt.pix.pixelformat != FourCc(format) &&
      !(format == PixelFormat::kMjpeg && f.fmt.pix.pixelformat == V4L2_PIX_FMT_JPEG))
    return InvalidArgument(std::string("the driver refused ") + FormatName(format) + " (it set " +
                           FourCcName(f.fmt.pix.pixelformat) + ")");
  granted_.format = format;
  granted_.size = cv::Size(static_cast<int>(f.fmt.pix.width), static_cast<int>(f.fmt.pix.height));
  granted_.bytes_per_line = f.fmt.pix.bytesperline;
  granted_.size_image = f.fmt.pix.sizeimage;
  if (granted_.size.width <= 0 || granted_.size.height <= 0 || granted_.size.width > 16384 ||
      granted_.size.height > 16384)
    return InvalidArgument("the driver granted an unusable size " + Dims(granted_.size));
  if (f.fmt.pix.field != V4L2_FIELD_NONE && f.fmt.pix.field != V4L2_FIELD_ANY)
    return InvalidArgument("the driver delivers interlaced fields (field " +
                           std::to_string(f.fmt.pix.field) + "); only progressive is supported");

  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (Ioctl(VIDIOC_G_PARM, &parm) == 0) {
    if (config.fps > 0 && (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
      // 1/fps as a fraction with three decimals of the rate.
      parm.parm.capture.timeperframe.numerator = 1000;
      parm.parm.capture.timeperframe.denominator =
          static_cast<std::uint32_t>(std::lround(config.fps * 1000));
      if (Ioctl(VIDIOC_S_PARM, &parm) != 0) return ErrnoStatus("VIDIOC_S_PARM", errno);
    }
    const auto& tpf = parm.parm.capture.timeperframe;
    if (tpf.numerator > 0 && tpf.denominator > 0)
      granted_.fps = static_cast<double>(tpf.denominator) / tpf.numerator;
  }
  return Status::Ok();
}

Status V4l2Device::MapAndStream(std::uint32_t count) {
  v4l2_requestbuffers req{};
  req.count = count;
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (Ioctl(VIDIOC_REQBUFS, &req) != 0) return ErrnoStatus("VIDIOC_REQBUFS (mmap)", errno);
  if (req.count < 2)
    return Unavailable("the driver granted " + std::to_string(req.count) +
                       " buffers; streaming needs at least 2");
  granted_.buffers = req.count;
  mappings_.reserve(req.count);
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (Ioctl(VIDIOC_QUERYBUF, &b) != 0) return ErrnoStatus("VIDIOC_QUERYBUF", errno);
    void* addr =
        ::mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_.get(), b.m.offset);
    if (addr == MAP_FAILED) return ErrnoStatus("mmap of a driver buffer", errno);
    mappings_.push_back({addr, b.length});
    if (Ioctl(VIDIOC_QBUF, &b) != 0) return ErrnoStatus("VIDIOC_QBUF", errno);
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (Ioctl(VIDIOC_STREAMON, &type) != 0) return ErrnoStatus("VIDIOC_STREAMON", errno);
  streaming_ = true;
  return Status::Ok();
}

V4l2Device::~V4l2Device() {
  if (streaming_) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    Ioctl(VIDIOC_STREAMOFF, &type);  // fails harmlessly on an unplugged device
  }
  for (const Mapping& m : mappings_) ::munmap(m.addr, m.length);
  // fd_ closes itself; closing releases the driver's buffers.
}

Status V4l2Device::Dequeue(int wait_ms, V4l2Buffer& out) {
  pollfd p{fd_.get(), POLLIN, 0};
  int r = ::poll(&p, 1, wait_ms);
  if (r < 0) {
    if (errno == EINTR) return Unavailable("interrupted");
    return ErrnoStatus("poll", errno);
  }
  if (r == 0) return Unavailable("no frame yet");
  if (p.revents & (POLLERR | POLLHUP | POLLNVAL)) {
    // An unplugged device wakes poll with POLLERR; DQBUF tells the errno.
    if (!(p.revents & POLLIN)) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      if (Ioctl(VIDIOC_DQBUF, &b) != 0 && errno != EAGAIN)
        return ErrnoStatus("VIDIOC_DQBUF", errno);
      return IoError("the device reports an error (poll revents " + std::to_string(p.revents) +
                     ")");
    }
  }
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  if (Ioctl(VIDIOC_DQBUF, &b) != 0) {
    if (errno == EAGAIN) return Unavailable("no frame yet");
    return ErrnoStatus("VIDIOC_DQBUF", errno);
  }
  if (b.index >= mappings_.size()) return Internal("the driver returned an unknown buffer index");
  out.index = b.index;
  out.sequence = b.sequence;
  out.flags = b.flags;
  out.timestamp = b.timestamp;
  out.raw = RawFrame{granted_.format, static_cast<const std::uint8_t*>(mappings_[b.index].addr),
                     // A raw frame's bytesused may be left 0 by older drivers: it is full.
                     b.bytesused == 0 && granted_.format != PixelFormat::kMjpeg
                         ? mappings_[b.index].length
                         : std::min<std::size_t>(b.bytesused, mappings_[b.index].length),
                     granted_.size, granted_.bytes_per_line};
  if (b.flags & V4L2_BUF_FLAG_ERROR) {
    FS_RETURN_IF_ERROR(Requeue(out));
    return Corrupt("the driver flagged the frame as damaged");
  }
  return Status::Ok();
}

Status V4l2Device::Requeue(const V4l2Buffer& buffer) {
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  b.index = buffer.index;
  if (Ioctl(VIDIOC_QBUF, &b) != 0) return ErrnoStatus("VIDIOC_QBUF", errno);
  return Status::Ok();
}

}  // namespace framescope::hal
