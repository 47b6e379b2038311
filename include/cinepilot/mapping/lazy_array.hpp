#pragma once
/// @file
/// A fixed-size array of trivially copyable T whose bytes start at zero and whose memory is
/// committed lazily, page by page, on first write (anonymous mmap). The grid and the distance
/// map encode their "never observed" state as all-zero bytes, so their resident memory grows
/// with the observed part of the volume rather than with the volume (docs/mapping.md).

#include <cstddef>
#include <cstring>
#include <type_traits>

namespace cinepilot::mapping {

class LazyZeroBytes {
 public:
  LazyZeroBytes() = default;
  /// @throws std::bad_alloc if the mapping fails.
  explicit LazyZeroBytes(std::size_t bytes);
  LazyZeroBytes(const LazyZeroBytes&) = delete;
  LazyZeroBytes& operator=(const LazyZeroBytes&) = delete;
  LazyZeroBytes(LazyZeroBytes&& o) noexcept : data_(o.data_), bytes_(o.bytes_) {
    o.data_ = nullptr;
    o.bytes_ = 0;
  }
  LazyZeroBytes& operator=(LazyZeroBytes&& o) noexcept;
  ~LazyZeroBytes();

  unsigned char* data() { return data_; }
  const unsigned char* data() const { return data_; }
  std::size_t size() const { return bytes_; }
  /// Bytes of this array resident in RAM now (mincore; 0 if the query fails).
  std::size_t residentBytes() const;
  /// Commits every page now (prefault: MADV_POPULATE_WRITE, or one write per page on kernels
  /// older than 5.14) without changing any byte, so later first writes take no page fault
  /// (docs/mapping.md, `mapping.prefault`). The content stays as it was: zero bytes still
  /// read as "never written". Call from the owner's thread while no one else accesses it.
  /// @return the bytes committed: size(), or 0 for an empty array or when the kernel refused
  ///         (out of memory: the array then stays lazy).
  std::size_t commit();
  /// Makes this a copy of `o` (same size required, else reallocates). Pages that are zero in
  /// `o` are not written unless they are non-zero here, so copies stay lazy too.
  void copyFrom(const LazyZeroBytes& o);

 private:
  unsigned char* data_ = nullptr;
  std::size_t bytes_ = 0;
};

template <class T>
class LazyZeroArray {
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  LazyZeroArray() = default;
  explicit LazyZeroArray(std::size_t n) : bytes_(n * sizeof(T)), n_(n) {}
  LazyZeroArray(const LazyZeroArray& o) : bytes_(o.bytes_.size()), n_(o.n_) {
    bytes_.copyFrom(o.bytes_);
  }
  LazyZeroArray& operator=(const LazyZeroArray& o) {
    if (this != &o) {
      bytes_.copyFrom(o.bytes_);
      n_ = o.n_;
    }
    return *this;
  }
  LazyZeroArray(LazyZeroArray&&) noexcept = default;
  LazyZeroArray& operator=(LazyZeroArray&&) noexcept = default;

  T* data() { return reinterpret_cast<T*>(bytes_.data()); }
  const T* data() const { return reinterpret_cast<const T*>(bytes_.data()); }
  T& operator[](std::size_t i) { return data()[i]; }
  const T& operator[](std::size_t i) const { return data()[i]; }
  std::size_t size() const { return n_; }
  std::size_t capacityBytes() const { return bytes_.size(); }
  std::size_t residentBytes() const { return bytes_.residentBytes(); }
  /// See LazyZeroBytes::commit.
  std::size_t commit() { return bytes_.commit(); }
  /// Raw byte access for owners that track which parts are in use.
  LazyZeroBytes& bytes() { return bytes_; }
  const LazyZeroBytes& bytes() const { return bytes_; }

 private:
  LazyZeroBytes bytes_;
  std::size_t n_ = 0;
};

}  // namespace cinepilot::mapping
