// A navigation client built on the OpenIGTLink reference library (Debian
// libopenigtlink-dev 1.11), run by .ci/run against `needle-twin serve`: the
// ProstateBRP sequences and error cases, each checked message by message
// (type, device, status code), and the ACK latency while the robot moves.
//
//   brp_client HOST PORT normal|faults
//
// The robot's true registration is the default scenario's: mri_from_robot =
// Rz(90) Ry(15), t = (2, -45, -80) mm; targets are given in the robot frame
// and sent in RAS through it. Exit 0 when every check passed.

#include <igtlClientSocket.h>
#include <igtlImageMessage.h>
#include <igtlMessageHeader.h>
#include <igtlStatusMessage.h>
#include <igtlStringMessage.h>
#include <igtlTransformMessage.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace {

struct Msg {
  std::string type, device, text;  // text: a STRING's string or a STATUS's error name
  int code = 0;
  std::string status;  // a STATUS's status string
  float m[4][4] = {};
};

int failures = 0;

void check(bool ok, const std::string& what) {
  std::printf("%s %s\n", ok ? "PASS" : "FAIL", what.c_str());
  if (!ok) ++failures;
}

typedef std::chrono::steady_clock Clock;

// Receives one message, or returns false on timeout or close.
bool receive(igtl::ClientSocket* s, Msg& out) {
  igtl::MessageHeader::Pointer h = igtl::MessageHeader::New();
  h->InitPack();
  int r = s->Receive(h->GetPackPointer(), h->GetPackSize());
  if (r != h->GetPackSize()) return false;
  h->Unpack();
  out = Msg();
  out.type = h->GetDeviceType();
  out.device = h->GetDeviceName();
  if (out.type == "STRING") {
    igtl::StringMessage::Pointer m = igtl::StringMessage::New();
    m->SetMessageHeader(h);
    m->AllocatePack();
    s->Receive(m->GetPackBodyPointer(), m->GetPackBodySize());
    if (!(m->Unpack(1) & igtl::MessageHeader::UNPACK_BODY)) return false;
    out.text = m->GetString();
  } else if (out.type == "STATUS") {
    igtl::StatusMessage::Pointer m = igtl::StatusMessage::New();
    m->SetMessageHeader(h);
    m->AllocatePack();
    s->Receive(m->GetPackBodyPointer(), m->GetPackBodySize());
    if (!(m->Unpack(1) & igtl::MessageHeader::UNPACK_BODY)) return false;
    out.code = m->GetCode();
    out.text = m->GetErrorName();
    out.status = m->GetStatusString();
  } else if (out.type == "TRANSFORM") {
    igtl::TransformMessage::Pointer m = igtl::TransformMessage::New();
    m->SetMessageHeader(h);
    m->AllocatePack();
    s->Receive(m->GetPackBodyPointer(), m->GetPackBodySize());
    if (!(m->Unpack(1) & igtl::MessageHeader::UNPACK_BODY)) return false;
    m->GetMatrix(out.m);
  } else {
    std::vector<char> skip(h->GetBodySizeToRead());
    if (!skip.empty()) s->Receive(skip.data(), skip.size());
  }
  return true;
}

std::string describe(const Msg& m) {
  if (m.type == "STATUS") return "STATUS " + m.device + " " + std::to_string(m.code) + " " + m.text;
  if (m.type == "STRING") return "STRING " + m.device + " " + m.text;
  return m.type + " " + m.device;
}

// Reads messages and checks them against `want`, strictly in order, as the
// protocol's reference navigation suite does: each entry is "TYPE DEVICE
// [CODE [NAME]]" (a prefix of the message's description); an entry that
// starts with '~' may be preceded by streamed TRANSFORM(CURRENT_POSITION)s
// (kept in *positions), which is allowed only while the robot moves. Any
// other message fails the step, naming it.
void expect(igtl::ClientSocket* s, const std::string& step, const std::vector<std::string>& want,
            std::vector<Msg>* positions = nullptr) {
  for (std::string w : want) {
    bool streamed = !w.empty() && w[0] == '~';
    if (streamed) w = w.substr(1);
    Msg m;
    bool ok = receive(s, m);
    while (ok && streamed && m.type == "TRANSFORM" && m.device == "CURRENT_POSITION") {
      if (positions) positions->push_back(m);
      ok = receive(s, m);
    }
    std::string d = ok ? describe(m) : std::string("(nothing)");
    bool match = ok && d.compare(0, w.size(), w) == 0;
    check(match, step + ": expected '" + w + "', got '" + d + "'");
    if (!match) return;  // the rest of the step would be read out of step
  }
}

// Checks that nothing comes for `ms` milliseconds (nothing unasked after a step).
void quiet(igtl::ClientSocket* s, int ms, const std::string& step) {
  s->SetReceiveTimeout(ms);
  Msg m;
  bool got = receive(s, m);
  s->SetReceiveTimeout(30000);
  check(!got, step + ": nothing more" + (got ? ", got '" + describe(m) + "'" : std::string()));
}

void send_string(igtl::ClientSocket* s, const std::string& device, const std::string& text) {
  igtl::StringMessage::Pointer m = igtl::StringMessage::New();
  m->SetDeviceName(device.c_str());
  m->SetString(text.c_str());
  m->Pack();
  s->Send(m->GetPackPointer(), m->GetPackSize());
}

void send_transform(igtl::ClientSocket* s, const std::string& device, float mat[4][4]) {
  igtl::TransformMessage::Pointer m = igtl::TransformMessage::New();
  m->SetDeviceName(device.c_str());
  igtl::Matrix4x4 copy;
  std::memcpy(copy, mat, sizeof(copy));
  m->SetMatrix(copy);
  m->Pack();
  s->Send(m->GetPackPointer(), m->GetPackSize());
}

// mri_from_robot of the default scenario: Rz(90) Ry(15), t = (2, -45, -80) mm.
void calibration(float m[4][4]) {
  const double c = std::cos(15.0 * M_PI / 180.0), s = std::sin(15.0 * M_PI / 180.0);
  const double r[3][3] = {{0, -1, 0}, {c, 0, s}, {-s, 0, c}};
  const double t[3] = {2, -45, -80};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) m[i][j] = (i == j) ? 1.0f : 0.0f;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m[i][j] = static_cast<float>(r[i][j]);
    m[i][3] = static_cast<float>(t[i]);
  }
}

// A target pose whose translation is the robot-frame point p (mm) in RAS.
void target(const double p[3], float m[4][4]) {
  float cal[4][4];
  calibration(cal);
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) m[i][j] = (i == j) ? 1.0f : 0.0f;
  for (int i = 0; i < 3; ++i) {
    double v = cal[i][3];
    for (int j = 0; j < 3; ++j) v += cal[i][j] * p[j];
    m[i][3] = static_cast<float>(v);
  }
}

const double kCentre[3] = {50.0, 0.0, 64.142};
const double kUnreachable[3] = {30.0, -20.0, -50.0};

std::vector<std::string> answers(const std::string& id, const std::string& phase) {
  return {"STRING ACK_" + id + " " + phase, "STATUS CURRENT_STATUS 1 " + phase};
}

// Sends CMD_<id> <phase> and expects its ACK, the CURRENT_STATUS and, when
// `status` is not empty, "STATUS <phase> <status>" (a code, maybe a reason),
// back to back; then `tail` (e.g. a last position).
void command(igtl::ClientSocket* s, const std::string& id, const std::string& phase, const std::string& status,
             const std::string& step, const std::vector<std::string>& tail = {}) {
  send_string(s, "CMD_" + id, phase);
  std::vector<std::string> want = answers(id, phase);
  if (!status.empty()) want.push_back("STATUS " + phase + " " + status);
  want.insert(want.end(), tail.begin(), tail.end());
  expect(s, step, want);
}

// The reference library's queries: GET_TRANS and GET_STATUS, header only.
void send_query(igtl::ClientSocket* s, const char* type, const char* device) {
  igtl::MessageBase::Pointer m;
  if (std::string(type) == "GET_TRANSFORM") m = igtl::GetTransformMessage::New();
  else if (std::string(type) == "GET_STATUS") m = igtl::GetStatusMessage::New();
  else m = igtl::GetImageMessage::New();
  m->SetDeviceName(device);
  m->Pack();
  s->Send(m->GetPackPointer(), m->GetPackSize());
}

void calibrate(igtl::ClientSocket* s, const std::string& id) {
  command(s, id, "CALIBRATION", "", "CALIBRATION");
  float cal[4][4];
  calibration(cal);
  send_transform(s, "CLB_" + id, cal);
  expect(s, "CALIBRATION transform", {"TRANSFORM ACK_" + id, "STATUS CALIBRATION 1"});
}

void set_target(igtl::ClientSocket* s, const std::string& id, const double p[3], bool reachable) {
  command(s, id, "TARGETING", "1", "TARGETING");
  float tgt[4][4];
  target(p, tgt);
  send_transform(s, "TGT_" + id, tgt);
  if (reachable)
    expect(s, "TARGETING target", {"TRANSFORM ACK_" + id, "STATUS TARGET 1", "TRANSFORM TARGET"});
  else
    expect(s, "TARGETING unreachable target", {"TRANSFORM ACK_" + id, "STATUS TARGET 10"});
}

int normal(igtl::ClientSocket* s) {
  // START_UP homes silently: no position before or after its answers.
  command(s, "0001", "START_UP", "1", "START_UP");
  quiet(s, 300, "START_UP");
  command(s, "0002", "PLANNING", "", "PLANNING");
  quiet(s, 100, "PLANNING");

  // Queries at rest: the position and the status.
  send_query(s, "GET_TRANSFORM", "CURRENT_POSITION");
  expect(s, "GET_TRANSFORM at rest", {"TRANSFORM CURRENT_POSITION"});
  send_query(s, "GET_STATUS", "CURRENT_STATUS");
  expect(s, "GET_STATUS at rest", {"STATUS CURRENT_STATUS 1 PLANNING"});
  send_query(s, "GET_IMAGE", "SCAN");
  expect(s, "GET_IMAGE (not a robot's query)", {"STATUS SCAN 4 NOT_FOUND"});

  // Error cases before a calibration: targeting refused.
  command(s, "0003", "TARGETING", "13", "TARGETING without calibration");
  // Move without a target: 13 and one position, no motion.
  command(s, "0004", "MOVE_TO_TARGET", "13", "MOVE_TO_TARGET without a target", {"TRANSFORM CURRENT_POSITION"});
  quiet(s, 200, "MOVE_TO_TARGET without a target");
  // An invalid calibration (scaled rotation): 10.
  command(s, "0005", "CALIBRATION", "", "CALIBRATION (invalid)");
  float bad[4][4];
  calibration(bad);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) bad[i][j] *= 1.1f;
  send_transform(s, "CLB_0005", bad);
  expect(s, "CALIBRATION invalid transform", {"TRANSFORM ACK_0005", "STATUS CALIBRATION 10"});

  // The normal sequence: positions only between the move's CURRENT_STATUS
  // and its STATUS, then a last one, then nothing.
  calibrate(s, "0006");
  set_target(s, "0007", kUnreachable, false);
  set_target(s, "0008", kCentre, true);
  std::vector<Msg> positions;
  send_string(s, "CMD_0009", "MOVE_TO_TARGET");
  expect(s, "MOVE_TO_TARGET",
         {"STRING ACK_0009 MOVE_TO_TARGET", "STATUS CURRENT_STATUS 1 MOVE_TO_TARGET", "~STATUS MOVE_TO_TARGET 1"},
         &positions);
  Msg pos;
  check(receive(s, pos) && pos.device == "CURRENT_POSITION", "MOVE_TO_TARGET: a last CURRENT_POSITION");
  quiet(s, 300, "MOVE_TO_TARGET");
  float goal[4][4];
  target(kCentre, goal);
  double d = 0;
  for (int i = 0; i < 3; ++i) d += (pos.m[i][3] - goal[i][3]) * (pos.m[i][3] - goal[i][3]);
  d = std::sqrt(d);
  char line[200];
  std::snprintf(line, sizeof line, "MOVE_TO_TARGET: reported tip %.4f mm from the accepted target (at most 0.05), %zu positions streamed",
                d, positions.size());
  check(d < 0.05 && positions.size() >= 2, line);
  // The position query answers the last reported position.
  send_query(s, "GET_TRANSFORM", "CURRENT_POSITION");
  Msg polled;
  check(receive(s, polled) && polled.device == "CURRENT_POSITION", "GET_TRANSFORM after the move");
  double q = 0;
  for (int i = 0; i < 3; ++i) q += (polled.m[i][3] - pos.m[i][3]) * (polled.m[i][3] - pos.m[i][3]);
  std::snprintf(line, sizeof line, "GET_TRANSFORM after the move: %.6f mm from the last position (at most 1e-6)", std::sqrt(q));
  check(std::sqrt(q) <= 1e-6, line);

  // MANUAL drops the target: a move after it does not move.
  command(s, "0010", "MANUAL", "1", "MANUAL");
  command(s, "0011", "MOVE_TO_TARGET", "13", "MOVE_TO_TARGET after MANUAL", {"TRANSFORM CURRENT_POSITION"});

  // STOP and EMERGENCY, idle.
  command(s, "0012", "STOP", "1", "STOP");
  command(s, "0013", "EMERGENCY", "1", "EMERGENCY");
  quiet(s, 100, "EMERGENCY");

  // STOP and EMERGENCY during a move, and the ACK latency while it moves.
  std::vector<double> latency_ms;
  const char* stops[2] = {"STOP", "EMERGENCY"};
  for (int k = 0; k < 2; ++k) {
    std::string t = k == 0 ? "0020" : "0040";
    set_target(s, t, kCentre, true);
    std::string mv = t.substr(0, 3) + "1";
    command(s, mv, "MOVE_TO_TARGET", "", std::string("MOVE_TO_TARGET before ") + stops[k]);
    // 100 commands while it moves, each timed from send to its ACK; the
    // ACK and CURRENT_STATUS back to back, positions only before the ACK.
    for (int i = 0; i < 100; ++i) {
      char id[16];
      std::snprintf(id, sizeof id, "%d", 1000 + 100 * k + i);
      Clock::time_point sent = Clock::now();
      send_string(s, std::string("CMD_") + id, "PLANNING");
      int before = failures;
      expect(s, std::string("PLANNING while moving ") + id,
             {std::string("~STRING ACK_") + id + " PLANNING", "STATUS CURRENT_STATUS 1 PLANNING"});
      latency_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - sent).count());
      if (failures != before) break;
    }
    std::string id = k == 0 ? "0030" : "0050";
    Clock::time_point sent = Clock::now();
    send_string(s, "CMD_" + id, stops[k]);
    Msg a;
    bool ok = receive(s, a);
    while (ok && a.device == "CURRENT_POSITION") ok = receive(s, a);
    double ms = std::chrono::duration<double, std::milli>(Clock::now() - sent).count();
    std::snprintf(line, sizeof line, "%s during MOVE_TO_TARGET acknowledged in %.1f ms (at most 100)", stops[k], ms);
    check(ok && a.device == "ACK_" + id && ms < 100.0, line);
    expect(s, std::string(stops[k]) + " during a move",
           {std::string("STATUS CURRENT_STATUS 1 ") + stops[k], std::string("STATUS ") + stops[k] + " 1"});
    quiet(s, 300, std::string(stops[k]) + " during a move");
    // The move ends without success; the target is gone.
    command(s, t.substr(0, 3) + "9", "MOVE_TO_TARGET", "13", std::string("MOVE_TO_TARGET after ") + stops[k],
            {"TRANSFORM CURRENT_POSITION"});
  }
  std::sort(latency_ms.begin(), latency_ms.end());
  double p99 = latency_ms.empty() ? 1e9 : latency_ms[static_cast<size_t>(0.99 * (latency_ms.size() - 1))];
  std::snprintf(line, sizeof line, "ACK latency over %zu commands while moving: median %.2f ms, p99 %.2f ms, max %.2f ms (p99 at most 100)",
                latency_ms.size(), latency_ms.empty() ? 0.0 : latency_ms[latency_ms.size() / 2], p99,
                latency_ms.empty() ? 0.0 : latency_ms.back());
  check(latency_ms.size() == 200 && p99 < 100.0, line);
  return failures;
}

// TARGETING, a target and MOVE_TO_TARGET refused with 13 (not ready).
void refused(igtl::ClientSocket* s, const std::string& id, const std::string& why) {
  command(s, id + "1", "TARGETING", "13", "TARGETING " + why);
  float tgt[4][4];
  target(kCentre, tgt);
  send_transform(s, "TGT_" + id + "1", tgt);
  expect(s, "target " + why, {"TRANSFORM ACK_" + id + "1", "STATUS TARGET 13"});
  command(s, id + "2", "MOVE_TO_TARGET", "13", "MOVE_TO_TARGET " + why, {"TRANSFORM CURRENT_POSITION"});
  quiet(s, 200, "MOVE_TO_TARGET " + why);
}

int faults(igtl::ClientSocket* s) {
  calibrate(s, "0001");
  command(s, "0002", "START_UP", "13", "START_UP with the start-up fault");
  refused(s, "001", "after the start-up fault");
  command(s, "0003", "START_UP", "1", "START_UP again");
  set_target(s, "0004", kCentre, true);
  send_string(s, "CMD_0005", "MOVE_TO_TARGET");
  expect(s, "MOVE_TO_TARGET with the hardware fault",
         {"STRING ACK_0005 MOVE_TO_TARGET", "STATUS CURRENT_STATUS 1 MOVE_TO_TARGET", "~STATUS MOVE_TO_TARGET 18 insertion",
          "TRANSFORM CURRENT_POSITION"});
  refused(s, "002", "after the hardware failure");
  command(s, "0006", "START_UP", "1", "START_UP after the hardware failure");
  set_target(s, "0007", kCentre, true);
  return failures;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s HOST PORT normal|faults\n", argv[0]);
    return 2;
  }
  igtl::ClientSocket::Pointer socket = igtl::ClientSocket::New();
  if (socket->ConnectToServer(argv[1], std::atoi(argv[2])) != 0) {
    std::fprintf(stderr, "cannot connect to %s:%s\n", argv[1], argv[2]);
    return 1;
  }
  socket->SetReceiveTimeout(30000);
  std::string which = argv[3];
  int f = which == "faults" ? faults(socket) : normal(socket);
  socket->CloseSocket();
  std::printf("%s: %d failure(s)\n", which.c_str(), f);
  return f == 0 ? 0 : 1;
}
