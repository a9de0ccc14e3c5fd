#include "daemon/record_queue.h"

#include <cstring>
#include <new>

namespace gyrod {

ChunkPool::Chunk* ChunkPool::take() {
    if (free_) {
        Chunk* c = free_;
        free_ = c->next_free;
        --free_count_;
        return c;
    }
    if (total_ >= max_total_) return nullptr;
    Chunk* c = new (std::nothrow) Chunk;
    if (c) ++total_;
    return c;
}

void ChunkPool::give(Chunk* c) {
    c->next_free = free_;
    free_ = c;
    ++free_count_;
}

void ChunkPool::trim(size_t keep) {
    while (free_count_ > keep) {
        Chunk* c = free_;
        free_ = c->next_free;
        delete c;
        --free_count_;
        --total_;
    }
}

void RecordQueue::set_capacity(size_t records) {
    clear();
    capacity_ = records;
    // One more chunk than the records fill: the head chunk may be part used.
    chunks_.assign((records + kChunkRecords - 1) / kChunkRecords + 1, nullptr);
}

char* RecordQueue::slot(size_t i) const {
    const size_t abs = head_ + i;
    return chunks_[(chunk_head_ + abs / kChunkRecords) % chunks_.size()]->data[abs % kChunkRecords];
}

uint16_t& RecordQueue::len(size_t i) const {
    const size_t abs = head_ + i;
    return chunks_[(chunk_head_ + abs / kChunkRecords) % chunks_.size()]->len[abs % kChunkRecords];
}

void RecordQueue::pop_front() {
    head_off_ = 0;
    --count_;
    if (++head_ == kChunkRecords || count_ == 0) {
        // The head chunk is done (or the queue is empty): back to the pool.
        pool_.give(chunks_[chunk_head_]);
        chunks_[chunk_head_] = nullptr;
        chunk_head_ = (chunk_head_ + 1) % chunks_.size();
        --chunk_count_;
        head_ = 0;
        if (count_ == 0)
            while (chunk_count_ > 0) {
                pool_.give(chunks_[chunk_head_]);
                chunks_[chunk_head_] = nullptr;
                chunk_head_ = (chunk_head_ + 1) % chunks_.size();
                --chunk_count_;
            }
    }
}

char* RecordQueue::push(bool& dropped) {
    dropped = false;
    pushed_ = false;
    if (capacity_ == 0) return nullptr;
    if (count_ == capacity_) {
        // Full: drop the oldest record not yet started.
        if (head_off_ > 0 && count_ >= 2) {
            std::memcpy(slot(1), slot(0), kRecordBytes);
            len(1) = len(0);
            const size_t off = head_off_;
            pop_front();
            head_off_ = off;
        } else {
            pop_front();
        }
        dropped = true;
    }
    const size_t abs = head_ + count_;
    if (abs / kChunkRecords == chunk_count_) {  // the tail chunk is full: borrow one more
        ChunkPool::Chunk* c = pool_.take();
        if (!c) return nullptr;
        chunks_[(chunk_head_ + chunk_count_) % chunks_.size()] = c;
        ++chunk_count_;
    }
    pushed_ = true;
    return slot(count_);
}

void RecordQueue::commit(size_t n) {
    if (!pushed_) return;
    len(count_) = uint16_t(n);
    ++count_;
    pushed_ = false;
}

void RecordQueue::cancel_push() { pushed_ = false; }

int RecordQueue::gather(iovec* iov, int max) const {
    int k = 0;
    for (size_t i = 0; i < count_ && k < max; ++i, ++k) {
        const size_t off = i == 0 ? head_off_ : 0;
        iov[k].iov_base = slot(i) + off;
        iov[k].iov_len = len(i) - off;
    }
    return k;
}

void RecordQueue::consume(size_t n) {
    while (n > 0 && count_ > 0) {
        const size_t left = len(0) - head_off_;
        if (n < left) {
            head_off_ += n;
            return;
        }
        n -= left;
        pop_front();
    }
}

void RecordQueue::clear() {
    while (count_ > 0) pop_front();
    while (chunk_count_ > 0) {  // a chunk borrowed for a push that was cancelled
        pool_.give(chunks_[chunk_head_]);
        chunks_[chunk_head_] = nullptr;
        chunk_head_ = (chunk_head_ + 1) % chunks_.size();
        --chunk_count_;
    }
    chunk_head_ = head_ = head_off_ = 0;
}

}  // namespace gyrod
