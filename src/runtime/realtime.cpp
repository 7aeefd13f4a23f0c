// Real-time set-up: every step attempted, reported with errno text and advice, enforce / warn.
#include "adpilot/runtime/realtime.hpp"

#include <alloca.h>
#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <sstream>
#include <utility>

namespace adpilot::runtime {

namespace {

std::string errno_text(int e) {
  return std::string(std::strerror(e)) + " (errno " + std::to_string(e) + ")";
}

std::string limit_text(RealtimeSyscalls& sys, int resource, const char* unit) {
  rlimit lim{};
  if (sys.get_limit(resource, lim) != 0) {
    return "unknown";
  }
  if (lim.rlim_cur == RLIM_INFINITY) {
    return "unlimited";
  }
  return std::to_string(static_cast<unsigned long long>(lim.rlim_cur)) + unit;
}

RealtimeStepReport lock_memory(RealtimeSyscalls& sys) {
  RealtimeStepReport r;
  r.step = "mlockall";
  r.requested = true;
  const int e = sys.lock_all_memory();
  if (e == 0) {
    r.ok = true;
    r.detail = "MCL_CURRENT | MCL_FUTURE locked";
    return r;
  }
  r.error_number = e;
  r.detail = "mlockall(MCL_CURRENT | MCL_FUTURE) failed: " + errno_text(e) +
             "; RLIMIT_MEMLOCK is " + limit_text(sys, RLIMIT_MEMLOCK, " bytes");
  r.advice =
      "raise the locked-memory limit: LimitMEMLOCK=infinity in the systemd unit, or "
      "'<user> - memlock unlimited' in /etc/security/limits.conf (ulimit -l), or grant "
      "CAP_IPC_LOCK";
  return r;
}

RealtimeStepReport prefault(RealtimeSyscalls& sys, std::size_t bytes) {
  RealtimeStepReport r;
  r.step = "stack prefault";
  r.requested = true;
  rlimit lim{};
  constexpr std::size_t kMarginBytes = 64 * 1024;  // room for the frames above us
  if (sys.get_limit(RLIMIT_STACK, lim) == 0 && lim.rlim_cur != RLIM_INFINITY &&
      bytes + kMarginBytes > lim.rlim_cur) {
    r.error_number = E2BIG;
    r.detail = "prefault of " + std::to_string(bytes) + " bytes exceeds the stack limit of " +
               std::to_string(static_cast<unsigned long long>(lim.rlim_cur)) +
               " bytes minus a 64 KiB margin";
    r.advice =
        "lower runtime stack prefault size, or raise the stack limit (ulimit -s, "
        "LimitSTACK= in the unit)";
    return r;
  }
  sys.prefault_stack(bytes);
  r.ok = true;
  r.detail = std::to_string(bytes) + " bytes touched";
  return r;
}

RealtimeStepReport set_fifo(RealtimeSyscalls& sys, int priority) {
  RealtimeStepReport r;
  r.step = "SCHED_FIFO";
  r.requested = true;
  const int max_priority = sys.fifo_priority_max();
  if (max_priority > 0 && priority > max_priority) {
    r.error_number = EINVAL;
    r.detail = "priority " + std::to_string(priority) + " is above the maximum " +
               std::to_string(max_priority);
    r.advice = "choose runtime priority in 1.." + std::to_string(max_priority);
    return r;
  }
  const int e = sys.set_fifo_priority(priority);
  if (e == 0) {
    r.ok = true;
    r.detail = "priority " + std::to_string(priority);
    return r;
  }
  r.error_number = e;
  r.detail = "sched_setscheduler(SCHED_FIFO, " + std::to_string(priority) +
             ") failed: " + errno_text(e) + "; RLIMIT_RTPRIO is " +
             limit_text(sys, RLIMIT_RTPRIO, "");
  if (e == EPERM) {
    r.advice = "allow real-time priority " + std::to_string(priority) +
               ": LimitRTPRIO=" + std::to_string(priority) +
               " (or CPUSchedulingPolicy=fifo) in the systemd unit and no RestrictRealtime=yes, "
               "or '<user> - rtprio " +
               std::to_string(priority) +
               "' in /etc/security/limits.conf (ulimit -r), or CAP_SYS_NICE; in a container "
               "add SYS_NICE and check the RT budget (cpu.rt_runtime_us)";
  } else {
    r.advice = "check the priority and the kernel's real-time group scheduling budget";
  }
  return r;
}

RealtimeStepReport set_affinity(RealtimeSyscalls& sys, const std::vector<int>& cpus) {
  RealtimeStepReport r;
  r.step = "CPU affinity";
  r.requested = true;
  std::string list;
  for (std::size_t i = 0; i < cpus.size(); ++i) {
    list += (i == 0 ? "" : ",") + std::to_string(cpus[i]);
  }
  const int e = sys.set_affinity(cpus);
  if (e == 0) {
    r.ok = true;
    r.detail = "CPUs " + list;
    return r;
  }
  r.error_number = e;
  r.detail = "sched_setaffinity(CPUs " + list + ") failed: " + errno_text(e);
  if (e == EINVAL) {
    r.advice =
        "use online CPUs allowed to this process (nproc, /sys/devices/system/cpu/online, "
        "the cgroup cpuset, CPUAffinity= in the unit)";
  } else {
    r.advice = "check the permissions and cpuset of the process";
  }
  return r;
}

RealtimeStepReport skipped(const char* step) {
  RealtimeStepReport r;
  r.step = step;
  r.ok = true;
  r.detail = "not requested";
  return r;
}

}  // namespace

// --- report -------------------------------------------------------------------------------------

bool RealtimeReport::all_ok() const {
  for (const auto& s : steps) {
    if (!s.ok) {
      return false;
    }
  }
  return true;
}

std::string RealtimeReport::to_string() const {
  std::ostringstream out;
  out << "real-time set-up (" << (policy == RealtimePolicy::kEnforce ? "enforce" : "warn")
      << "): " << (all_ok() ? "all steps ok" : "FAILED steps") << '\n';
  for (const auto& s : steps) {
    out << "  " << s.step << ": " << (s.ok ? "ok" : "FAILED") << " (" << s.detail << ')';
    if (!s.advice.empty()) {
      out << "; advice: " << s.advice;
    }
    out << '\n';
  }
  return out.str();
}

RealtimeError::RealtimeError(RealtimeReport report)
    : std::runtime_error(report.to_string()), report_(std::move(report)) {}

// --- real system calls --------------------------------------------------------------------------

int PosixRealtimeSyscalls::lock_all_memory() {
  return mlockall(MCL_CURRENT | MCL_FUTURE) == 0 ? 0 : errno;
}

int PosixRealtimeSyscalls::set_fifo_priority(int priority) {
  sched_param param{};
  param.sched_priority = priority;
  return sched_setscheduler(0, SCHED_FIFO, &param) == 0 ? 0 : errno;
}

int PosixRealtimeSyscalls::set_affinity(const std::vector<int>& cpus) {
  cpu_set_t set;
  CPU_ZERO(&set);
  for (int cpu : cpus) {
    if (cpu < 0 || cpu >= CPU_SETSIZE) {
      return EINVAL;
    }
    CPU_SET(cpu, &set);
  }
  return sched_setaffinity(0, sizeof(set), &set) == 0 ? 0 : errno;
}

int PosixRealtimeSyscalls::get_limit(int resource, rlimit& out) {
  return getrlimit(static_cast<__rlimit_resource_t>(resource), &out) == 0 ? 0 : errno;
}

int PosixRealtimeSyscalls::fifo_priority_max() {
  return sched_get_priority_max(SCHED_FIFO);
}

// noinline: the touched frame is popped on return, leaving the pages mapped (and locked after
// mlockall), so later deeper calls in the loop take no page fault.
__attribute__((noinline)) void PosixRealtimeSyscalls::prefault_stack(std::size_t bytes) {
  auto* p = static_cast<volatile unsigned char*>(alloca(bytes));
  const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
  for (std::size_t i = 0; i < bytes; i += page) {
    p[i] = 0;
  }
}

// --- the step -----------------------------------------------------------------------------------

RealtimeReport apply_realtime_setup(const RealtimeRequest& request, RealtimeSyscalls& sys) {
  if (request.fifo_priority < 0 || request.fifo_priority > 99) {
    throw std::invalid_argument(
        "real-time set-up: priority must be in 0..99 (0 = unchanged), got " +
        std::to_string(request.fifo_priority));
  }
  for (int cpu : request.cpu_affinity) {
    if (cpu < 0) {
      throw std::invalid_argument("real-time set-up: CPU numbers must be >= 0, got " +
                                  std::to_string(cpu));
    }
  }
  RealtimeReport report;
  report.policy = request.policy;
  report.steps.push_back(request.lock_memory ? lock_memory(sys) : skipped("mlockall"));
  report.steps.push_back(request.stack_prefault_bytes > 0
                             ? prefault(sys, request.stack_prefault_bytes)
                             : skipped("stack prefault"));
  report.steps.push_back(request.fifo_priority > 0 ? set_fifo(sys, request.fifo_priority)
                                                   : skipped("SCHED_FIFO"));
  report.steps.push_back(!request.cpu_affinity.empty() ? set_affinity(sys, request.cpu_affinity)
                                                       : skipped("CPU affinity"));
  if (request.policy == RealtimePolicy::kEnforce && !report.all_ok()) {
    throw RealtimeError(std::move(report));
  }
  return report;
}

}  // namespace adpilot::runtime
