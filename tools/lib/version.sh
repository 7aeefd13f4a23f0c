# Sourced by the tools for --version: prints "<tool> (adpilot) <version>", the version being
# project(adpilot VERSION ...) of the top-level CMakeLists.txt (the programs' --version too).
adpilot_print_version() {  # tool-name
  local root version
  root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
  version=$(sed -n 's/^project(adpilot VERSION \([0-9][0-9.]*\).*/\1/p' "$root/CMakeLists.txt")
  if [ -z "$version" ]; then
    echo "$1: no 'project(adpilot VERSION ...)' line in $root/CMakeLists.txt" >&2
    return 1
  fi
  echo "$1 (adpilot) $version"
}
