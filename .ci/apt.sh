# Sourced by the .ci/install-*.sh scripts: apt_install PACKAGE... installs
# Debian packages, through sudo unless already root.
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  SUDO="sudo"
fi

apt_install() {
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "$@"
}
