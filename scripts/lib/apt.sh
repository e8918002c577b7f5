# Sourced by the setup scripts: installs Debian packages that are not installed yet.
#   apt_install_missing TAG PKG...   apt-get install (sudo when not root) of the PKGs dpkg does not
#                                    list as installed; prints "[TAG] ..." lines; one apt-get update
#                                    per process, only when something is missing

is_installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

_VECSET_APT_UPDATED=0
apt_install_missing() {
  local tag=$1
  shift
  local missing=() p
  for p in "$@"; do is_installed "$p" || missing+=("$p"); done
  if [ ${#missing[@]} -eq 0 ]; then
    echo "[$tag] installed: $*"
    return 0
  fi
  local sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  if [ "$_VECSET_APT_UPDATED" -eq 0 ]; then
    echo "[$tag] apt-get update"
    $sudo apt-get update -qq
    _VECSET_APT_UPDATED=1
  fi
  echo "[$tag] installing: ${missing[*]}"
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    "${missing[@]}"
}
