#include "master/lss_configure.hpp"

#include <fmt/format.h>

#include <chrono>
#include <memory>
#include <stdexcept>

#include "canopen/lss_master.hpp"

namespace master {

namespace {

bool part_matches(const std::optional<std::uint32_t>& want, std::uint32_t got) { return !want || *want == got; }
bool parts_overlap(const std::optional<std::uint32_t>& x, const std::optional<std::uint32_t>& y) {
  return !x || !y || *x == *y;
}

// One fastscan after the other on the master's bus, each found device given
// its axis's node-ID. Owns the LSS master engine while it runs.
class LssConfigureRun : public std::enable_shared_from_this<LssConfigureRun> {
 public:
  LssConfigureRun(Master& m, LssConfigureRequest request, Master::Done<LssConfigureReport> done)
      : m_(m),
        request_(std::move(request)),
        done_(std::move(done)),
        lss_(m.logger(), canopen::LssMasterConfig{request_.step_timeout}),
        start_(m.executor().now()) {}

  void start() {
    m_.driver().add(lss_);
    scan();
  }

 private:
  canopen::FrameSink& out() { return m_.driver().sink(); }

  void scan() {
    auto self = shared_from_this();
    lss_.fastscan(m_.executor().now(), out(), [self](const canopen::LssMasterResult& r) { self->found(r); });
    m_.driver().poke();
  }

  void found(const canopen::LssMasterResult& r) {
    if (r.status != canopen::LssMasterStatus::Ok || !r.address) return confirm_none_left();
    const canopen::LssAddress address = *r.address;
    const AxisLssAddress* match = nullptr;
    for (const auto& a : request_.axes) {
      if (a.matches(address)) match = &a;
    }
    if (match == nullptr) {
      report_.unknown = address;
      report_.failure = Failure{FailureKind::WrongDevice, 0,
                                fmt::format("a device with {} has no node-ID, and no axis of {} has that LSS address",
                                            to_string(address), m_.robot().source),
                                "give the axis it drives that serial_number (and vendor_id, product_code, "
                                "revision_number where they tell it apart)"};
      lss_.switch_state_global(canopen::LssState::Waiting, out());
      return finish();
    }
    const cia402::AxisSettings& axis = *match->axis;
    auto self = shared_from_this();
    lss_.configure_node_id(axis.node, m_.executor().now(), out(), [self, address, &axis](const auto& c) {
      self->configured(address, axis, c);
    });
    m_.driver().poke();
  }

  void configured(const canopen::LssAddress& address, const cia402::AxisSettings& axis,
                  const canopen::LssMasterResult& c) {
    // Back to waiting either way: given a node-ID, the device boots with it.
    lss_.switch_state_global(canopen::LssState::Waiting, out());
    if (c.status != canopen::LssMasterStatus::Ok) {
      report_.failure = Failure{
          FailureKind::WrongDevice, axis.node,
          fmt::format("the device with {} did not take node-ID {} (axis {}): {}", to_string(address), axis.node,
                      axis.name,
                      c.status == canopen::LssMasterStatus::NoResponse
                          ? std::string("no answer")
                          : fmt::format("error code {}, specific error {}", c.error_code, c.specific_error)),
          "check that no other device answers LSS on this bus"};
      return finish();
    }
    m_.logger()->info("LSS: {} is axis {}: node-ID {}", to_string(address), axis.name, axis.node);
    report_.configured.push_back({address, axis.name, axis.node});
    rescans_ = 0;
    scan();
  }

  // The fastscan found no one: a device whose answer to one step came late
  // drops out of a scan the same way, so ask whether any device without a
  // node-ID is left (identify non-configured remote slave) before believing it.
  void confirm_none_left() {
    auto self = shared_from_this();
    lss_.identify_non_configured(m_.executor().now(), out(), [self](const canopen::LssMasterResult& r) {
      if (r.status != canopen::LssMasterStatus::Ok) return self->finish();
      if (self->rescans_ < kRescans) {
        ++self->rescans_;
        self->m_.logger()->warn("LSS: a device without a node-ID answers, but the fastscan lost it (an answer "
                                "later than {} ms?): scanning again",
                                std::chrono::duration<double, std::milli>(self->request_.step_timeout).count());
        return self->scan();
      }
      self->report_.failure = Failure{FailureKind::MissingNode, 0,
                                      fmt::format("a device without a node-ID answers, but {} fastscans in a row "
                                                  "could not single it out",
                                                  kRescans + 1),
                                      "give the fastscan steps more time (ds402-master lss scan --timeout-ms)"};
      self->finish();
    });
    m_.driver().poke();
  }

  void finish() {
    m_.driver().remove(lss_);
    report_.duration = m_.executor().now() - start_;
    // Reported from the executor, not from inside the LSS engine's callback:
    // the run (and the engine in it) may end with the report.
    auto self = shared_from_this();
    m_.executor().post([self] {
      auto done = std::move(self->done_);
      done(self->report_);
    });
  }

  Master& m_;
  LssConfigureRequest request_;
  Master::Done<LssConfigureReport> done_;
  canopen::LssMaster lss_;
  canopen::TimePoint start_;
  LssConfigureReport report_;
  static constexpr int kRescans = 3;
  int rescans_ = 0;  // fastscans in a row that lost a device that is there
};

}  // namespace

bool AxisLssAddress::matches(const canopen::LssAddress& a) const {
  return a.serial_number == serial_number && part_matches(vendor_id, a.vendor_id) &&
         part_matches(product_code, a.product_code) && part_matches(revision_number, a.revision_number);
}

bool AxisLssAddress::overlaps(const AxisLssAddress& o) const {
  return serial_number == o.serial_number && parts_overlap(vendor_id, o.vendor_id) &&
         parts_overlap(product_code, o.product_code) && parts_overlap(revision_number, o.revision_number);
}

std::vector<AxisLssAddress> axis_lss_addresses(const cia402::RobotSettings& robot) {
  std::vector<AxisLssAddress> out;
  for (const auto& axis : robot.axes) {
    if (!axis.serial_number) continue;
    const AxisLssAddress address{&axis, *axis.serial_number, axis.vendor_id, axis.product_code,
                                 axis.revision_number};
    for (const auto& other : out) {
      if (other.overlaps(address)) {
        throw std::invalid_argument(fmt::format(
            "axes {} and {} could have the same LSS address (serial number 0x{:08X}) in {}: give them different "
            "serial_number, or the vendor_id / product_code / revision_number that tell them apart",
            other.axis->name, axis.name, address.serial_number, robot.source));
      }
    }
    out.push_back(address);
  }
  return out;
}

std::string to_string(const canopen::LssAddress& a) {
  return fmt::format("vendor 0x{:08X} product 0x{:08X} revision 0x{:08X} serial 0x{:08X}", a.vendor_id,
                     a.product_code, a.revision_number, a.serial_number);
}

void lss_configure(Master& master, LssConfigureRequest request, Master::Done<LssConfigureReport> done) {
  std::make_shared<LssConfigureRun>(master, std::move(request), std::move(done))->start();
}

}  // namespace master
