// SPDX-License-Identifier: Apache-2.0
#include "app/file_system.hpp"

#include <cerrno>
#include <cstring>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace magcal::daemon {
namespace {

tl::unexpected<Error> errnoFail(const std::string& what, const std::string& path, int err) {
    return fail(err == ENOENT ? ErrorCode::NOT_FOUND : ErrorCode::IO_ERROR,
                what + " " + path + ": " + std::strerror(err));
}

class Fd {
public:
    explicit Fd(int fd) noexcept : m_fd(fd) {}
    Fd(const Fd&) = delete;
    Fd& operator=(const Fd&) = delete;
    ~Fd() {
        if (m_fd >= 0) {
            ::close(m_fd);
        }
    }
    int get() const noexcept { return m_fd; }
    /// Close now and report the error (close can report deferred write errors, e.g. on NFS).
    int close() noexcept {
        const int r = ::close(m_fd);
        m_fd = -1;
        return r;
    }

private:
    int m_fd;
};

}  // namespace

Result<std::vector<std::uint8_t>> PosixFileSystem::readFile(const std::string& path) {
    Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
    if (fd.get() < 0) {
        return errnoFail("cannot open", path, errno);
    }
    std::vector<std::uint8_t> out;
    std::uint8_t buf[8192];
    for (;;) {
        const ssize_t n = ::read(fd.get(), buf, sizeof buf);
        if (n < 0) {
            if (errno == EINTR) {
                continue;
            }
            return errnoFail("cannot read", path, errno);
        }
        if (n == 0) {
            break;
        }
        out.insert(out.end(), buf, buf + n);
    }
    return out;
}

Result<void> PosixFileSystem::writeFileSynced(const std::string& path,
                                              std::span<const std::uint8_t> bytes) {
    Fd fd(::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640));
    if (fd.get() < 0) {
        return errnoFail("cannot create", path, errno);
    }
    std::size_t done = 0;
    while (done < bytes.size()) {
        const ssize_t n = ::write(fd.get(), bytes.data() + done, bytes.size() - done);
        if (n < 0) {
            if (errno == EINTR) {
                continue;
            }
            return errnoFail("cannot write", path, errno);
        }
        done += static_cast<std::size_t>(n);
    }
    if (::fsync(fd.get()) != 0) {
        return errnoFail("cannot fsync", path, errno);
    }
    if (fd.close() != 0) {
        return errnoFail("cannot close", path, errno);
    }
    return {};
}

Result<void> PosixFileSystem::rename(const std::string& from, const std::string& to) {
    if (::rename(from.c_str(), to.c_str()) != 0) {
        return errnoFail("cannot rename " + from + " to", to, errno);
    }
    return {};
}

Result<void> PosixFileSystem::syncDir(const std::string& dir) {
    Fd fd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
    if (fd.get() < 0) {
        return errnoFail("cannot open directory", dir, errno);
    }
    if (::fsync(fd.get()) != 0) {
        return errnoFail("cannot fsync directory", dir, errno);
    }
    return {};
}

Result<void> PosixFileSystem::makeDirs(const std::string& dir) {
    if (dir.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT, "empty state directory path");
    }
    struct stat existing {};
    if (::stat(dir.c_str(), &existing) == 0 && S_ISDIR(existing.st_mode)) {
        return {};  // the usual case (every state write): no allocation, one syscall
    }
    std::size_t pos = 0;
    while (pos != std::string::npos) {
        pos = dir.find('/', pos + 1);
        const std::string part = dir.substr(0, pos);
        if (::mkdir(part.c_str(), 0750) != 0 && errno != EEXIST) {
            return errnoFail("cannot create directory", part, errno);
        }
    }
    struct stat st {};
    if (::stat(dir.c_str(), &st) != 0) {
        return errnoFail("cannot stat", dir, errno);
    }
    if (!S_ISDIR(st.st_mode)) {
        return fail(ErrorCode::IO_ERROR, "not a directory: " + dir);
    }
    return {};
}

Result<void> PosixFileSystem::remove(const std::string& path) {
    if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
        return errnoFail("cannot remove", path, errno);
    }
    return {};
}

}  // namespace magcal::daemon
