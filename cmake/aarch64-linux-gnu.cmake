# Toolchain file: cross-compiling for the Jetson's aarch64 (ARMv8, Linux, glibc) on a Debian
# x86-64 machine (tools/run-aarch64, docs/platforms.md):
# - GCC for arm64 with its glibc and libstdc++ from crossbuild-essential-arm64
#   (/usr/aarch64-linux-gnu);
# - the dependencies' arm64 packages unpacked by tools/aarch64-sysroot into ADPILOT_AARCH64_SYSROOT
#   (cache variable or environment; default build-aarch64/sysroot of the source tree), a
#   multiarch tree (usr/include, usr/lib/aarch64-linux-gnu);
# - Eigen and Catch2 (header-only) and the programs the build runs (lcm-gen, Python) from the host;
# - the tests run under qemu-user (CMAKE_CROSSCOMPILING_EMULATOR): ctest and Catch2's test
#   discovery prefix it; binaries the tests start through a shell run through binfmt_misc, with
#   QEMU_LD_PREFIX (set by tools/run-aarch64) for the guest's loader.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

if(NOT ADPILOT_AARCH64_SYSROOT)
  if(DEFINED ENV{ADPILOT_AARCH64_SYSROOT})
    set(ADPILOT_AARCH64_SYSROOT "$ENV{ADPILOT_AARCH64_SYSROOT}")
  else()
    get_filename_component(ADPILOT_AARCH64_SYSROOT "${CMAKE_CURRENT_LIST_DIR}/../build-aarch64/sysroot"
                           ABSOLUTE)
  endif()
endif()
set(ADPILOT_AARCH64_SYSROOT "${ADPILOT_AARCH64_SYSROOT}" CACHE PATH
    "arm64 dependency tree made by tools/aarch64-sysroot")
if(NOT EXISTS "${ADPILOT_AARCH64_SYSROOT}/usr/include/yaml-cpp")
  message(FATAL_ERROR "no arm64 dependency tree at ${ADPILOT_AARCH64_SYSROOT}: run tools/aarch64-sysroot")
endif()
set(adpilot_arm64_libs "${ADPILOT_AARCH64_SYSROOT}/usr/lib/aarch64-linux-gnu"
                       "${ADPILOT_AARCH64_SYSROOT}/lib/aarch64-linux-gnu")

# Libraries and their CMake packages from the arm64 tree (then the cross toolchain's own);
# header-only packages (Eigen, Catch2) may come from the host; programs always from the host.
set(CMAKE_FIND_ROOT_PATH "${ADPILOT_AARCH64_SYSROOT}" /usr/aarch64-linux-gnu)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)

# pkg-config (LCM, glib, libsodium, libsystemd): the arm64 tree's .pc files, paths inside it.
set(ENV{PKG_CONFIG_SYSROOT_DIR} "${ADPILOT_AARCH64_SYSROOT}")
set(ENV{PKG_CONFIG_LIBDIR}
    "${ADPILOT_AARCH64_SYSROOT}/usr/lib/aarch64-linux-gnu/pkgconfig:${ADPILOT_AARCH64_SYSROOT}/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_PATH} "")

# The dependencies' own dependencies (lcm → glib → pcre2, libsystemd → zstd, …) are found
# through -rpath-link at link time; at run time the build tree's binaries find all of them
# through their RPATH (--disable-new-dtags: a RUNPATH would serve the direct ones only).
string(REPLACE ";" ":" adpilot_arm64_path "${adpilot_arm64_libs}")
set(adpilot_arm64_link "-Wl,-rpath-link,${adpilot_arm64_path} -Wl,--disable-new-dtags")
set(CMAKE_EXE_LINKER_FLAGS_INIT "${adpilot_arm64_link}")
set(CMAKE_SHARED_LINKER_FLAGS_INIT "${adpilot_arm64_link}")
set(CMAKE_MODULE_LINKER_FLAGS_INIT "${adpilot_arm64_link}")
set(CMAKE_BUILD_RPATH ${adpilot_arm64_libs})

find_program(ADPILOT_QEMU_AARCH64 qemu-aarch64-static)
if(ADPILOT_QEMU_AARCH64)
  # The guest's loader, glibc and libstdc++: the cross toolchain's.
  set(CMAKE_CROSSCOMPILING_EMULATOR "${ADPILOT_QEMU_AARCH64};-L;/usr/aarch64-linux-gnu")
endif()
