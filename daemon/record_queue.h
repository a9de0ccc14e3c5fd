// A client's queue of records (RATE lines or binary records), each in a
// fixed 1 KiB slot. Slots come in chunks from a pool the server shares, so
// a client's memory grows with what it has queued (a client that connects and
// leaves costs none), and a chunk one client frees serves the next: after
// warm-up, queueing allocates nothing. At `capacity` records the queue drops
// its oldest record not yet started (a record half sent is never torn).
#pragma once
#include <sys/uio.h>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace gyrod {

constexpr size_t kRecordBytes = 1024;  // one RATE line is ~450 bytes, ~800 with the longest id and frame
constexpr size_t kChunkRecords = 32;   // 32 KiB a chunk

// Owns every chunk; a queue borrows them. The free list is intrusive, so
// giving a chunk back never allocates. Outlives the queues that borrow.
class ChunkPool {
public:
    struct Chunk {
        char data[kChunkRecords][kRecordBytes];
        uint16_t len[kChunkRecords];
        Chunk* next_free = nullptr;
    };
    ChunkPool() = default;
    ~ChunkPool() { trim(0); }
    ChunkPool(const ChunkPool&) = delete;
    ChunkPool& operator=(const ChunkPool&) = delete;

    // The most chunks lent and free together: all clients' queues share this memory.
    void set_max_chunks(size_t n) { max_total_ = n; }
    Chunk* take();  // a free chunk, else a new one (nullptr at max_chunks or out of memory)
    void give(Chunk* c);
    void trim(size_t keep);  // frees all but `keep` free chunks (housekeeping, not the sample path)
    size_t free_chunks() const { return free_count_; }
    size_t chunks() const { return total_; }  // lent and free

private:
    Chunk* free_ = nullptr;
    size_t free_count_ = 0, total_ = 0;
    size_t max_total_ = SIZE_MAX;
};

class RecordQueue {
public:
    explicit RecordQueue(ChunkPool& pool) : pool_(pool) {}
    ~RecordQueue() { clear(); }
    RecordQueue(const RecordQueue&) = delete;
    RecordQueue& operator=(const RecordQueue&) = delete;

    // The most records held; sizes the (small) chunk table. Empties the queue.
    void set_capacity(size_t records);
    size_t capacity() const { return capacity_; }
    size_t size() const { return count_; }
    bool empty() const { return count_ == 0; }
    bool head_started() const { return head_off_ > 0; }  // the head record is partly sent

    // A slot at the tail for a record of up to kRecordBytes; commit(len) keeps
    // it. Returns nullptr when no chunk can be had. `dropped` tells whether the
    // oldest record went to make room.
    char* push(bool& dropped);
    void commit(size_t len);
    void cancel_push();  // the record did not fit its slot after all

    // The queued bytes from the head, at most `max` pieces; then consume(n)
    // after n of them were sent.
    int gather(iovec* iov, int max) const;
    void consume(size_t n);
    void clear();

private:
    char* slot(size_t i) const;  // i-th record from the head
    uint16_t& len(size_t i) const;
    void pop_front();

    ChunkPool& pool_;
    std::vector<ChunkPool::Chunk*> chunks_;  // a ring: chunk_count_ borrowed chunks from chunk_head_
    size_t chunk_head_ = 0, chunk_count_ = 0;
    size_t head_ = 0;  // first record's slot in the head chunk
    size_t count_ = 0, head_off_ = 0, capacity_ = 0;
    bool pushed_ = false;
};

}  // namespace gyrod
