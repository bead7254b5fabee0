// The MJPEG camera of the VM test: feeds a video's frames, JPEG-encoded,
// into a v4l2loopback device, so framescoped captures real MJPEG through
// V4L2 (vivid offers raw formats only). Each JPEG written is also saved as
// OUT_DIR/NNNNNN.jpg, so the test can check that a selected frame is
// stored byte for byte as the camera sent it.
//   mjpeg-feeder DEVICE VIDEO OUT_DIR FPS SECONDS
// Built on the host by tests/vm/run (g++ and OpenCV), run inside the VM.
#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <thread>
#include <vector>

int main(int argc, char** argv) {
  if (argc != 6) {
    std::fprintf(stderr, "usage: mjpeg-feeder DEVICE VIDEO OUT_DIR FPS SECONDS\n");
    return 2;
  }
  const double fps = std::atof(argv[4]);
  const double seconds = std::atof(argv[5]);
  cv::VideoCapture cap(argv[2]);
  cv::Mat frame;
  if (!cap.read(frame)) {
    std::fprintf(stderr, "mjpeg-feeder: cannot read %s\n", argv[2]);
    return 1;
  }
  int fd = ::open(argv[1], O_RDWR);
  if (fd < 0) {
    std::perror(argv[1]);
    return 1;
  }
  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  f.fmt.pix.width = static_cast<unsigned>(frame.cols);
  f.fmt.pix.height = static_cast<unsigned>(frame.rows);
  f.fmt.pix.pixelformat = V4L2_PIX_FMT_MJPEG;
  f.fmt.pix.field = V4L2_FIELD_NONE;
  f.fmt.pix.sizeimage = 1u << 20;  // the largest JPEG a frame may take
  if (::ioctl(fd, VIDIOC_S_FMT, &f) != 0) {
    std::perror("VIDIOC_S_FMT (output, MJPEG)");
    return 1;
  }
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  parm.parm.output.timeperframe = {1000, static_cast<unsigned>(fps * 1000)};
  ::ioctl(fd, VIDIOC_S_PARM, &parm);  // advisory
  const auto period = std::chrono::duration<double>(1.0 / fps);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  auto next = std::chrono::steady_clock::now();
  std::vector<unsigned char> jpeg;
  unsigned long n = 0;
  while (std::chrono::steady_clock::now() < end) {
    if (!cap.read(frame)) {  // loop the video
      cap.set(cv::CAP_PROP_POS_FRAMES, 0);
      continue;
    }
    cv::imencode(".jpg", frame, jpeg, {cv::IMWRITE_JPEG_QUALITY, 85});
    if (::write(fd, jpeg.data(), jpeg.size()) != static_cast<ssize_t>(jpeg.size())) {
      std::perror("write");
      return 1;
    }
    char name[64];
    std::snprintf(name, sizeof name, "/%06lu.jpg", n++);
    if (FILE* out = std::fopen((std::string(argv[3]) + name).c_str(), "wb")) {
      std::fwrite(jpeg.data(), 1, jpeg.size(), out);
      std::fclose(out);
    }
    next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
    std::this_thread::sleep_until(next);
  }
  std::printf("mjpeg-feeder: wrote %lu frames\n", n);
  return 0;
}
