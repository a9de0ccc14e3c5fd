// A single-producer single-consumer ring of fixed capacity, allocated once.
// The reader thread of a device pushes; the event loop pops. Lock-free: one
// atomic index each, acquire/release ordering. The capacity is rounded up to
// a power of two, so an index maps to a slot with a mask.
#pragma once
#include <atomic>
#include <cstddef>
#include <vector>

namespace gyrod {

template <typename T>
class SpscRing {
public:
    explicit SpscRing(size_t capacity) : slots_(round_up_pow2(capacity)), mask_(slots_.size() - 1) {}

    // Producer only. False when full (the caller counts the loss).
    bool push(const T& v) {
        const size_t head = head_.load(std::memory_order_relaxed);
        if (head - tail_.load(std::memory_order_acquire) == slots_.size()) return false;
        slots_[head & mask_] = v;
        head_.store(head + 1, std::memory_order_release);
        return true;
    }
    // Consumer only. False when empty.
    bool pop(T& out) {
        const size_t tail = tail_.load(std::memory_order_relaxed);
        if (tail == head_.load(std::memory_order_acquire)) return false;
        out = slots_[tail & mask_];
        tail_.store(tail + 1, std::memory_order_release);
        return true;
    }
    bool empty() const { return head_.load(std::memory_order_acquire) == tail_.load(std::memory_order_acquire); }
    size_t capacity() const { return slots_.size(); }

    static size_t round_up_pow2(size_t n) {
        size_t p = 1;
        while (p < n) p <<= 1;
        return p;
    }

private:
    std::vector<T> slots_;
    const size_t mask_;
    alignas(64) std::atomic<size_t> head_{0};
    alignas(64) std::atomic<size_t> tail_{0};
};

}  // namespace gyrod
