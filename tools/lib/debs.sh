# Sourced by tools/aarch64-sysroot and tools/oldest-root: fetches distribution packages with
# `apt-get --download-only` under a private APT state and unpacks them with `dpkg-deb -x` into a
# tree. The machine's own APT sources are read (copied into the private state, the suite
# renamed when another release is asked for) and never changed; no architecture is added to the
# machine's dpkg and nothing is installed on it.

# adpilot_unpack_debs ARCH SUITE STATE-DIR DEST skip|only REGEX PACKAGE...
#   ARCH       dpkg architecture of the packages (amd64, arm64)
#   SUITE      release codename (the machine's own, or an older one, e.g. bullseye)
#   skip REGEX unpack every downloaded package but those whose file name (NAME_VERSION_ARCH.deb)
#              matches; only REGEX: just those that match
adpilot_unpack_debs() {
  local arch=$1 suite=$2 state=$3 dest=$4 mode=$5 regex=$6
  shift 6
  local codename=""
  if [ -r /etc/os-release ]; then
    codename=$(. /etc/os-release && echo "${VERSION_CODENAME:-}")
  fi
  rm -rf "$state"
  mkdir -p "$dest" "$state/lists/partial" "$state/archives/partial" "$state/conf" "$state/sources"
  state=$(cd "$state" && pwd)  # APT takes relative paths as relative to its own directories
  dest=$(cd "$dest" && pwd)
  : >"$state/status"
  local f
  for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list /etc/apt/sources.list.d/*.sources; do
    [ -f "$f" ] || continue
    if [ -n "$codename" ] && [ "$suite" != "$codename" ]; then
      sed -E "s/(^|[[:space:]])$codename(-[a-z]+)?([[:space:]]|$)/\\1$suite\\2\\3/g" "$f" \
        >"$state/sources/$(basename "$f")"
    else
      cp "$f" "$state/sources/"
    fi
  done
  local opts=(
    -o "APT::Architecture=$arch" -o "APT::Architectures::=$arch"
    -o "Dir::State=$state" -o "Dir::State::Lists=$state/lists" -o "Dir::State::status=$state/status"
    -o "Dir::Cache=$state" -o "Dir::Cache::Archives=$state/archives"
    -o "Dir::Etc::SourceList=$state/sources/none" -o "Dir::Etc::SourceParts=$state/sources"
    -o "Dir::Etc::Parts=$state/conf" -o "Dir::Etc::Preferences=$state/conf/none"
    -o "Dir::Etc::PreferencesParts=$state/conf"
    -o "Debug::NoLocking=1" -o "APT::Install-Recommends=0" -o "APT::Get::Assume-Yes=1" -q=2
  )
  echo "$(basename "$0"): fetching the $suite $arch package lists (private APT state in $state)"
  apt-get "${opts[@]}" update
  echo "$(basename "$0"): downloading $* and their dependencies ($suite, $arch)"
  apt-get "${opts[@]}" --download-only install "$@"
  local deb count=0
  for deb in "$state"/archives/*.deb; do
    if [[ $(basename "$deb") =~ $regex ]]; then
      [ "$mode" = only ] || continue
    else
      [ "$mode" = skip ] || continue
    fi
    dpkg-deb -x "$deb" "$dest"
    basename "$deb" >>"$dest/.adpilot-debs"  # what the tree holds, with versions
    count=$((count + 1))
  done
  # Absolute links (e.g. usr/lib/<arch>/libfoo.so -> /lib/<arch>/libfoo.so.1) would point into
  # the build machine: make them relative to the tree.
  local link target
  while IFS= read -r -d '' link; do
    target=$(readlink "$link")
    case "$target" in
      /*) ln -sfn "$(realpath -m --relative-to="$(dirname "$link")" "$dest$target")" "$link" ;;
    esac
  done < <(find "$dest" -type l -print0)
  find "$state/archives" -name "*.deb" -delete
  echo "$(basename "$0"): unpacked $count packages into $dest"
}
