#include "cinepilot/mapping/lazy_array.hpp"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <new>
#include <vector>

namespace cinepilot::mapping {

namespace {
std::size_t pageSize() {
  static const std::size_t p = std::size_t(sysconf(_SC_PAGESIZE));
  return p;
}
bool allZero(const unsigned char* p, std::size_t n) {
  // Word-wise scan; pages are page-aligned so n is a multiple of 8 except maybe the tail.
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, p + i, 8);
    if (w != 0) return false;
  }
  for (; i < n; ++i)
    if (p[i] != 0) return false;
  return true;
}
}  // namespace

LazyZeroBytes::LazyZeroBytes(std::size_t bytes) : bytes_(bytes) {
  if (bytes == 0) return;
  void* p = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) throw std::bad_alloc();
  data_ = static_cast<unsigned char*>(p);
}

LazyZeroBytes& LazyZeroBytes::operator=(LazyZeroBytes&& o) noexcept {
  if (this != &o) {
    if (data_ != nullptr) munmap(data_, bytes_);
    data_ = o.data_;
    bytes_ = o.bytes_;
    o.data_ = nullptr;
    o.bytes_ = 0;
  }
  return *this;
}

LazyZeroBytes::~LazyZeroBytes() {
  if (data_ != nullptr) munmap(data_, bytes_);
}

std::size_t LazyZeroBytes::residentBytes() const {
  if (data_ == nullptr) return 0;
  const std::size_t ps = pageSize();
  const std::size_t pages = (bytes_ + ps - 1) / ps;
  std::vector<unsigned char> vec(pages);
  if (mincore(data_, bytes_, vec.data()) != 0) return 0;
  std::size_t resident = 0;
  for (const unsigned char c : vec) resident += (c & 1);
  return resident * ps;
}

std::size_t LazyZeroBytes::commit() {
  if (data_ == nullptr) return 0;
#ifdef MADV_POPULATE_WRITE
  // One call faults every page in writable, as a write would, but leaves the content alone.
  if (madvise(data_, bytes_, MADV_POPULATE_WRITE) == 0) return bytes_;
  // ENOMEM / EFAULT / EHWPOISON: the memory cannot be committed; touching it would only get
  // the process killed. Leave it lazy and let the caller say so.
  if (errno != EINVAL) return 0;
#endif
  // Older kernels (EINVAL): write each page's first byte back to itself. A read alone would
  // only map the shared zero page, and the first real write would still fault.
  volatile unsigned char* p = data_;
  const std::size_t ps = pageSize();
  for (std::size_t off = 0; off < bytes_; off += ps) p[off] = p[off];
  return bytes_;
}

void LazyZeroBytes::copyFrom(const LazyZeroBytes& o) {
  if (this == &o) return;
  if (bytes_ != o.bytes_) *this = LazyZeroBytes(o.bytes_);
  const std::size_t ps = pageSize();
  for (std::size_t off = 0; off < bytes_; off += ps) {
    const std::size_t n = std::min(ps, bytes_ - off);
    if (!allZero(o.data_ + off, n)) {
      std::memcpy(data_ + off, o.data_ + off, n);
    } else if (!allZero(data_ + off, n)) {
      std::memset(data_ + off, 0, n);
    }
  }
}

}  // namespace cinepilot::mapping
