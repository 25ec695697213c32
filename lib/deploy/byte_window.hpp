#pragma once
/// The unparsed bytes of a serial stream, shared by the stream parsers (DYNAMIXEL status packets,
/// the LDS-01 stream): bytes are appended as they arrive, consumed as packets are taken, and
/// skipped while resynchronizing, one resync counted per run of skipped bytes.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace cpo::deploy {

/// A stream parser's byte counts (its stats struct derives from this).
struct StreamCounts {
  std::uint64_t bytes = 0;    ///< fed in
  std::uint64_t resyncs = 0;  ///< runs of bytes skipped to reach the next packet start
  std::uint64_t skipped = 0;  ///< bytes skipped while resynchronizing
};

class ByteWindow {
 public:
  /// Appends `bytes`; the consumed prefix is dropped once it is all there is or 4 KiB long.
  void feed(std::span<const std::uint8_t> bytes, StreamCounts& counts) {
    if (start_ > 0 && (start_ == buffer_.size() || start_ >= 4096)) {
      buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(start_));
      start_ = 0;
    }
    buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
    counts.bytes += bytes.size();
  }
  /// The bytes not yet consumed or skipped.
  const std::uint8_t* data() const { return buffer_.data() + start_; }
  std::size_t size() const { return buffer_.size() - start_; }
  /// A packet of `count` bytes was taken: it ends a run of skipped bytes.
  void consume(std::size_t count) {
    start_ += count;
    skipping_ = false;
  }
  /// `count` bytes are not the start of a packet.
  void skip(std::size_t count, StreamCounts& counts) {
    if (count == 0) return;
    if (!skipping_) {
      ++counts.resyncs;
      skipping_ = true;
    }
    counts.skipped += count;
    start_ += count;
  }
  /// Forgets everything buffered (not counted: the caller skips what it wants counted first).
  void clear() {
    buffer_.clear();
    start_ = 0;
    skipping_ = false;
  }

 private:
  std::vector<std::uint8_t> buffer_;
  std::size_t start_ = 0;
  bool skipping_ = false;  ///< in a run of skipped bytes (one resync per run)
};

}  // namespace cpo::deploy
